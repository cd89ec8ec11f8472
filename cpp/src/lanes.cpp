// smic: the lane stepper (see lanes.hpp).
#include "smic/lanes.hpp"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>
#include <string>

#include <Eigen/Core>

#include "smic/step.hpp"

namespace smic {
namespace {
using Vec = Eigen::Map<Eigen::VectorXd>;
constexpr int kWidths[] = {2, 4, 8};

// the lane form of generated function fi at `width` in model's table, or -1
int lane_form(const Model& model, int fi, int width) {
  if (fi < 0) return -1;
  return model.find(std::string(model.functions[fi].name) + ".lanes" + std::to_string(width));
}

// fi's lane form at `width` takes `width` lanes of each of fi's inputs and outputs
bool lane_shape(const Model& model, int lane, int fi, int width) {
  const FunctionEntry& f = model.functions[lane];
  const FunctionEntry& s = model.functions[fi];
  bool ok = f.n_in == s.n_in && f.n_out == s.n_out;
  for (int i = 0; ok && i < s.n_in; ++i) ok = f.in_sizes[i] == width * s.in_sizes[i];
  for (int j = 0; ok && j < s.n_out; ++j) ok = f.out_rows[j] == width * s.out_rows[j];
  return ok;
}

// The element-wise loops of a step, written once (`*_body`, inlined) and compiled per width
// for the instruction set its lane forms need (8: AVX-512F, 4: AVX2; the stepper uses a width
// only where the CPU has it, lane_widths), so a loop over the W x nx interleaved state is a
// few whole-vector operations.  Never contracted into FMAs: every element takes `step`'s
// operations (the portable scalar code has no FMA), bit for bit.
#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#define SMIC_LANE_ISA(isa) __attribute__((target(isa), optimize("fp-contract=off")))
#elif defined(__x86_64__) && defined(__clang__)
#pragma clang fp contract(off)
#define SMIC_LANE_ISA(isa) __attribute__((target(isa)))
#else
#define SMIC_LANE_ISA(isa)
#endif
#define SMIC_INLINE inline __attribute__((always_inline))

// out = a + c b (the RK stage states: x + (c h) k)
SMIC_INLINE void axpy_body(std::size_t N, double* out, const double* a, const double* c,
                           const double* b) {
  for (std::size_t j = 0; j < N; ++j) out[j] = a[j] + c[j] * b[j];
}
// out = x + (h / 6) (k1 + 2 k2 + 2 k3 + k4), `step`'s RK4 update
SMIC_INLINE void rk4_body(std::size_t N, double* out, const double* x, const double* h6,
                          const double* k1, const double* k2, const double* k3,
                          const double* k4) {
  for (std::size_t j = 0; j < N; ++j)
    out[j] = x[j] + h6[j] * (((k1[j] + 2.0 * k2[j]) + 2.0 * k3[j]) + k4[j]);
}
// out = x + (0.5 h) (k1 + k2), `step`'s Heun update
SMIC_INLINE void heun_body(std::size_t N, double* out, const double* x, const double* hh,
                           const double* k1, const double* k2) {
  for (std::size_t j = 0; j < N; ++j) out[j] = x[j] + hh[j] * (k1[j] + k2[j]);
}
// W doubles and W masks as one vector (GCC/Clang vector extensions, as the lane forms)
template <int W>
struct LaneVec;
template <>
struct LaneVec<2> {
  typedef double V __attribute__((vector_size(16)));
  typedef long long M __attribute__((vector_size(16)));
};
template <>
struct LaneVec<4> {
  typedef double V __attribute__((vector_size(32)));
  typedef long long M __attribute__((vector_size(32)));
};
template <>
struct LaneVec<8> {
  typedef double V __attribute__((vector_size(64)));
  typedef long long M __attribute__((vector_size(64)));
};

// eval_reference's base for W lanes at their times t: x_d = x0 + v0 t, x_d_dot = v0, 0
template <int W>
SMIC_INLINE void reference_body(int m, const double* x0, const double* v0, const double* t,
                                double* ref) {
  using V = typename LaneVec<W>::V;
  V tv, a, b;
  const V zero = V{};
  std::memcpy(&tv, t, sizeof(V));
  for (int r = 0; r < m; ++r) {
    std::memcpy(&a, x0 + r * W, sizeof(V));
    std::memcpy(&b, v0 + r * W, sizeof(V));
    a = a + b * tv;
    std::memcpy(ref + r * W, &a, sizeof(V));
    std::memcpy(ref + (m + r) * W, &b, sizeof(V));
    std::memcpy(ref + (2 * m + r) * W, &zero, sizeof(V));
  }
}
// x <- xn in the lanes with on[l] = 1 (the others keep theirs), and bad[l] = 1 for a lane
// whose new state fails check_state's |x_i| <= bound (NaN fails it); masks as 1.0 / 0.0
template <int W>
SMIC_INLINE void commit_body(int n, const double* on, const double* bound, const double* xn,
                             double* x, double* bad) {
  // one lane vector per state component
  using V = typename LaneVec<W>::V;
  using M = typename LaneVec<W>::M;
  V keep, lim, v, xi;
  std::memcpy(&keep, on, sizeof(V));
  std::memcpy(&lim, bound, sizeof(V));
  const M sel = keep != 0.0;                     // -1: the lane steps
  const M magnitude = M{} + 0x7fffffffffffffffLL;  // |v|: the sign bit cleared, exact
  M fail = M{};
  for (int i = 0; i < n; ++i) {
    std::memcpy(&v, xn + i * W, sizeof(V));
    std::memcpy(&xi, x + i * W, sizeof(V));
    xi = sel ? v : xi;
    std::memcpy(x + i * W, &xi, sizeof(V));
    fail |= ~((V)((M)v & magnitude) <= lim);  // NaN compares false: fails
  }
  for (int l = 0; l < W; ++l) bad[l] = fail[l] ? 1.0 : 0.0;
}
}  // namespace

// one set per width, compiled for its instruction set (lanes.hpp: LaneKernels)
#define SMIC_LANE_KERNELS(W, ISA)                                                          \
  namespace {                                                                              \
  ISA void axpy##W(std::size_t N, double* o, const double* a, const double* c,             \
                   const double* b) {                                                      \
    axpy_body(N, o, a, c, b);                                                              \
  }                                                                                        \
  ISA void rk4##W(std::size_t N, double* o, const double* x, const double* h,              \
                  const double* k1, const double* k2, const double* k3, const double* k4) { \
    rk4_body(N, o, x, h, k1, k2, k3, k4);                                                  \
  }                                                                                        \
  ISA void heun##W(std::size_t N, double* o, const double* x, const double* h,             \
                   const double* k1, const double* k2) {                                   \
    heun_body(N, o, x, h, k1, k2);                                                         \
  }                                                                                        \
  ISA void reference##W(int m, const double* x0, const double* v0, const double* t,        \
                        double* ref) {                                                     \
    reference_body<W>(m, x0, v0, t, ref);                                                  \
  }                                                                                        \
  ISA void commit##W(int n, const double* on, const double* bound, const double* xn,       \
                     double* x, double* bad) {                                             \
    commit_body<W>(n, on, bound, xn, x, bad);                                              \
  }                                                                                        \
  }                                                                                        \
  const LaneKernels kLaneKernels##W = {axpy##W, rk4##W, heun##W, reference##W, commit##W};
SMIC_LANE_KERNELS(2, )
SMIC_LANE_KERNELS(4, SMIC_LANE_ISA("avx2"))
SMIC_LANE_KERNELS(8, SMIC_LANE_ISA("avx512f"))

namespace {
}  // namespace

std::vector<int> lane_widths(const Model& model) {
  std::vector<int> w;
  for (int width : kWidths) {
    // a lane form is compiled for its width's instruction set (smic_codegen.lanes): usable
    // only where the CPU has it
    if (width > native_lane_width()) continue;
    bool all = true;  // every stage function the library holds (variant groups) has this form
    for (int fi : model.f_rhs) all = all && (fi < 0 || lane_form(model, fi, width) >= 0);
    if (all) w.push_back(width);
  }
  return w;
}

int native_lane_width() {
#if defined(__x86_64__) && defined(__GNUC__)
  if (__builtin_cpu_supports("avx512f")) return 8;
  if (__builtin_cpu_supports("avx2")) return 4;
#endif
  return 2;
}

int auto_lane_width(const Model& model) {
  int best = 1;
  for (int w : lane_widths(model))
    if (w <= native_lane_width()) best = w;
  return best;
}

int rhs_variant(const Data& d) {
  return stage_variant(d.plant, d.nominal);  // model.hpp: the one rule
}

LaneStepper::LaneStepper(const Model& model, int width) : model_(model), width_(width) {
  kern_ = width == 8 ? &kLaneKernels8 : width == 4 ? &kLaneKernels4 : &kLaneKernels2;
  for (int v = 0; v < 3; ++v) {
    const int scalar = model.f_rhs[v];
    if (scalar < 0) continue;  // a variant group the library lacks: validate() refuses its runs
    fn_[v] = lane_form(model, scalar, width);
    const std::string name = model.functions[scalar].name;
    if (fn_[v] < 0)
      throw std::invalid_argument("model " + model.name + " has no lane form " + name +
                                  ".lanes" + std::to_string(width) +
                                  " (lane widths it carries: regenerate or compile it again)");
    const FunctionEntry& s = model.functions[scalar];
    if (s.n_in != 8 || s.n_out != 1 || !lane_shape(model, fn_[v], scalar, width))
      throw std::invalid_argument("model " + model.name + ": " + name + ".lanes" +
                                  std::to_string(width) + " does not take " +
                                  std::to_string(width) + " lanes of " + name + "'s inputs");
    const int aux = model.f_rhs_aux[v];
    fn_aux_[v] = lane_form(model, aux, width);
    if (fn_aux_[v] >= 0 && !lane_shape(model, fn_aux_[v], aux, width)) fn_aux_[v] = -1;
  }
  // a specialisation computes its parent's values bit for bit, so its lane form is only a
  // faster way to the same lanes; without one (an older lane build) the parent's serves
  for (const Specialisation& sp : model.specialisations) {
    const int lane = lane_form(model, sp.f_stage, width);
    if (lane >= 0 && lane_shape(model, lane, sp.f_stage, width))
      fn_special_.emplace_back(sp.f_stage, lane);
  }
  const std::size_t W = width, nx = model.nx;
  const FunctionEntry& s = model.functions[model.f_init];  // the closed-loop inputs
  for (int i = 0; i < 8; ++i) in_[i].assign(W * s.in_sizes[i], 0.0);
  x_.assign(W * nx, 0.0);
  xs_.assign(W * nx, 0.0);
  for (auto& k : k_) k.assign(W * nx, 0.0);
  for (auto& k : hv_) k.assign(W * nx, 0.0);
  aux_.assign(W * model.naux, 0.0);
  t_.assign(W, 0.0);
  h_.assign(W, 0.0);
  t0_.assign(W, 0.0);
  ref_x0_.assign(W * model.m, 0.0);
  ref_v0_.assign(W * model.m, 0.0);
  bound_.assign(W, 0.0);
  blend_t0_.assign(W, 0.0);
  on_.assign(W, 0.0);
  bad_.assign(W, 0.0);
  for (auto* v : {&ok_, &road_, &resident_}) v->assign(W, 0);
}

void LaneStepper::load(int l, const Data& d) {
  const int W = width_, n = model_.nx, m = model_.m;
  const std::vector<double>* src[4] = {&d.p, &d.pm, &d.pc, &d.pe};
  for (int j = 0; j < 4; ++j) {
    std::vector<double>& dst = in_[3 + j];
    const std::size_t nj = dst.size() / W;
    for (std::size_t k = 0; k < nj; ++k) dst[k * W + l] = (*src[j])[k];
  }
  // the reference's base x0 + v0 t, v0, 0 is written for every lane at once (stage_inputs);
  // F_d is constant
  for (int r = 0; r < m; ++r) {
    ref_x0_[r * W + l] = d.ref_x0[r];
    ref_v0_[r * W + l] = d.ref_v0[r];
    in_[1][(3 * m + r) * W + l] = d.F_d[r];
  }
  // before its earliest blend a run's reference is its base (add_blends adds nothing)
  double from = std::numeric_limits<double>::infinity();
  for (const Blend& b : d.blends) from = std::min(from, b.t0);
  blend_t0_[l] = from;
  road_[l] = d.road_kind != RoadKind::kNone;
  if (!road_[l]) eval_road(model_, d, 0.0, in_[2].data() + l, W);  // zeros, once per run
  // a run without the zero-order hold (begin_step and end_step touch its state) and without
  // limits checks needs nothing of its Data between samples but the clock: its state stays
  // here (see lanes.hpp)
  resident_[l] = d.control != ControlMode::kZeroOrderHold && d.limits == LimitMode::kOff &&
                 d.integrator != Integrator::kSemiImplicitEuler;
  bound_[l] = checked_bound(d);
  h_[l] = d.dt;
  for (int i = 0; i < n; ++i) {
    x_[i * W + l] = d.x[i];
    hv_[0][i * W + l] = 0.5 * d.dt;  // the step factors per element: see step
    hv_[1][i * W + l] = d.dt;
    hv_[2][i * W + l] = d.dt / 6.0;
  }
  for (std::size_t i = 0; i < d.hold.size(); ++i) in_[7][i * W + l] = d.hold[i];
}

void LaneStepper::store(int l, Data& d) const {
  if (!resident_[l]) return;  // its Data holds the state
  const int W = width_, n = model_.nx;
  double* x = d.x.data();
  for (int i = 0; i < n; ++i) x[i] = x_[i * W + l];
}

void LaneStepper::stage_inputs(Data* const* d, const unsigned char* active) {
  const int W = width_, m = model_.m;
  // eval_reference's base for every lane at once (an idle lane computes on its last inputs;
  // nobody reads it), then per lane the blends and the road of the runs that have them
  double* ref = in_[1].data();
  kern_->reference(m, ref_x0_.data(), ref_v0_.data(), t_.data(), ref);
  for (int l = 0; l < W; ++l) {
    if (!active[l]) continue;
    if (t_[l] > blend_t0_[l]) add_blends(model_, *d[l], t_[l], ref + l, W);
    if (road_[l]) eval_road(model_, *d[l], t_[l], in_[2].data() + l, W);
  }
}

bool LaneStepper::stage(Data* const* d, const unsigned char* active, bool new_time,
                        const double* xin, double* kout) {
  if (new_time) stage_inputs(d, active);
  const double* arg[8];
  for (int i = 0; i < 8; ++i) arg[i] = in_[i].data();
  arg[0] = xin;
  double* res[1] = {kout};
  return model_.functions[stage_fn_].eval(arg, res, nullptr, nullptr, 0) == 0;
}

bool LaneStepper::eval_aux(Data* const* d, const unsigned char* want) {
  const int W = width_, nx = model_.nx, naux = model_.naux;
  int first = -1;
  for (int l = 0; l < W && first < 0; ++l)
    if (want[l]) first = l;
  if (first < 0) return true;
  // the sampled lanes' Data get their state (the sink reads it); a lane whose Data holds it
  // (not resident) gives it to the lane call
  for (int l = 0; l < W; ++l) {
    if (!want[l]) continue;
    Data& dl = *d[l];
    t_[l] = dl.t;
    if (resident_[l]) {
      store(l, dl);
    } else {
      for (int i = 0; i < nx; ++i) x_[i * W + l] = dl.x[i];
      for (std::size_t i = 0; i < dl.hold.size(); ++i) in_[7][i * W + l] = dl.hold[i];
    }
  }
  const int v = rhs_variant(*d[first]);
  if (fn_aux_[v] < 0) {  // no lane form of *_aux: the scalar one per lane (as sample_state)
    bool ok = true;
    for (int l = 0; l < W; ++l)
      if (want[l]) {
        Data& dl = *d[l];
        ok = rhs(model_, dl, dl.t, dl.x.data(), dl.k4.data(), dl.aux.data()) && ok;
      }
    return ok;
  }
  stage_inputs(d, want);
  const double* arg[8];
  for (int i = 0; i < 8; ++i) arg[i] = in_[i].data();
  arg[0] = x_.data();
  double* res[2] = {k_[3].data(), aux_.data()};
  if (model_.functions[fn_aux_[v]].eval(arg, res, nullptr, nullptr, 0) != 0) return false;
  for (int l = 0; l < W; ++l) {
    if (!want[l]) continue;
    double* a = d[l]->aux.data();
    for (int j = 0; j < naux; ++j) a[j] = aux_[j * W + l];
  }
  return true;
}

void LaneStepper::step(Data* const* d, const unsigned char* active) {
  const int W = width_, n = model_.nx;
  unsigned char* on = ok_.data();
  int first = -1;
  for (int l = 0; l < W; ++l) {
    on[l] = 0;
    if (!active[l]) continue;
    Data& dl = *d[l];
    if (!resident_[l]) {
      // the zero-order hold samples the controller (scalar, as in `step`); this lane's state
      // and hold come from its Data
      if (!begin_step(model_, dl)) {
        eval_failed(dl, dl.t);
        continue;
      }
      for (int i = 0; i < n; ++i) x_[i * W + l] = dl.x[i];
      for (std::size_t i = 0; i < dl.hold.size(); ++i) in_[7][i * W + l] = dl.hold[i];
    }
    t0_[l] = dl.t;
    on[l] = 1;
    if (first < 0) first = l;
  }
  if (first < 0) return;
  variant_ = rhs_variant(*d[first]);
  // the specialised lane form when every active lane's run calls that specialisation (its
  // reset chose it: stage_function), else the variant's general one (the same values)
  stage_fn_ = fn_[variant_];
  const int fs = d[first]->f_stage;
  for (const auto& [scalar, lane] : fn_special_) {
    if (scalar != fs) continue;
    bool all = true;
    for (int l = 0; l < W && all; ++l) all = !on[l] || d[l]->f_stage == fs;
    if (all) stage_fn_ = lane;
  }
  const Integrator integ = d[first]->integrator;
  // the step factors per element ([i * W + l]: lane l's 0.5 h, h, h / 6, set by load), so
  // each RK combination is one flat loop the compiler vectorises
  const double *hh = hv_[0].data(), *h1 = hv_[1].data(), *h6 = hv_[2].data();
  // a failed lane call fails every lane of it at its step's start time, in its start state
  auto fail_all = [&] {
    for (int l = 0; l < W; ++l)
      if (on[l]) {
        store(l, *d[l]);
        eval_failed(*d[l], d[l]->t);
      }
  };
  // the stage times t + c h of every lane (`step`: t, t + h/2, t + h)
  auto times = [&](double c) {
    for (int l = 0; l < W; ++l) t_[l] = t0_[l] + c * h_[l];
  };
  // `step`'s Eigen expressions element by element, every lane at once (idle lanes compute on
  // stale values nobody reads): out = a + (c h) b with c h from hv_
  const std::size_t N = static_cast<std::size_t>(n) * W;
  const LaneKernels& K = *kern_;
  double *x = x_.data(), *xs = xs_.data();
  double *k1 = k_[0].data(), *k2 = k_[1].data(), *k3 = k_[2].data(), *k4 = k_[3].data();
  switch (integ) {
    case Integrator::kRK4:
      times(0.0);
      if (!stage(d, on, true, x, k1)) return fail_all();
      K.axpy(N, xs, x, hh, k1);
      times(0.5);
      if (!stage(d, on, true, xs, k2)) return fail_all();
      K.axpy(N, xs, x, hh, k2);
      if (!stage(d, on, false, xs, k3)) return fail_all();  // the same time: same inputs
      K.axpy(N, xs, x, h1, k3);
      times(1.0);
      if (!stage(d, on, true, xs, k4)) return fail_all();
      // x += (h / 6) * (k1 + 2 k2 + 2 k3 + k4), into xs first: an idle lane keeps its state
      K.rk4(N, xs, x, h6, k1, k2, k3, k4);
      break;
    case Integrator::kHeun:
      times(0.0);
      if (!stage(d, on, true, x, k1)) return fail_all();
      K.axpy(N, xs, x, h1, k1);
      times(1.0);
      if (!stage(d, on, true, xs, k2)) return fail_all();
      // x += (0.5 h) * (k1 + k2)
      K.heun(N, xs, x, hh, k1, k2);
      break;
    case Integrator::kSemiImplicitEuler: {
      times(0.0);
      if (!stage(d, on, true, x, k1)) return fail_all();
      const int nq = model_.nq;
      for (int l = 0; l < W; ++l) {  // per lane in its Data (never resident), as `step`
        if (!on[l]) continue;
        Data& dl = *d[l];
        const double hl = dl.dt;
        for (int i = 0; i < n; ++i) dl.k1[i] = k1[i * W + l];
        Vec xl(dl.x.data(), n), k1l(dl.k1.data(), n), k2l(dl.k2.data(), n);
        xl.tail(n - nq) += hl * k1l.tail(n - nq);
        if (model_.velocity_is_qdot) {
          xl.head(nq) += hl * xl.segment(nq, model_.nv);
        } else {  // q' = S(q) v with the generated qdot, as in `step`
          const FunctionEntry& f = model_.functions[model_.f_qdot];
          const double** arg = dl.arg.data();
          arg[0] = dl.x.data();
          arg[1] = dl.x.data() + nq;
          arg[2] = dl.p.data();
          dl.res[0] = dl.k2.data();
          if (f.eval(arg, dl.res.data(), dl.iw.data(), dl.w.data(), 0) != 0) {
            eval_failed(dl, dl.t);
            on[l] = 0;
            continue;
          }
          xl.head(nq) += hl * k2l.head(nq);
        }
      }
      for (int l = 0; l < W; ++l)
        if (on[l]) end_step(model_, *d[l]);
      return;
    }
  }
  // the new state of the stepping lanes, and end_step's state check of all of them at once:
  // |x_i| <= bound, false for NaN (check_state); a lane failing it, or with more to check
  // (not resident), goes through end_step on its Data
  for (int l = 0; l < W; ++l) on_[l] = on[l] ? 1.0 : 0.0;
  K.commit(n, on_.data(), bound_.data(), xs, x, bad_.data());
  const double* bad = bad_.data();
  for (int l = 0; l < W; ++l) {
    if (!on[l]) continue;
    Data& dl = *d[l];
    if (resident_[l] && bad[l] == 0.0) {
      advance_clock(dl);
      dl.status = Status::kOk;
      continue;
    }
    if (resident_[l]) {
      store(l, dl);
    } else {
      double* xl = dl.x.data();
      for (int i = 0; i < n; ++i) xl[i] = x[i * W + l];
    }
    end_step(model_, dl);
  }
}

}  // namespace smic
