// smic: the lane stepper (see lanes.hpp).
#include "smic/lanes.hpp"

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
  ok_.assign(W, 0);
  const_ref_.assign(W, 0);
  const_road_.assign(W, 0);
}

void LaneStepper::load(int l, const Data& d) {
  const int W = width_;
  const std::vector<double>* src[4] = {&d.p, &d.pm, &d.pc, &d.pe};
  for (int j = 0; j < 4; ++j) {
    std::vector<double>& dst = in_[3 + j];
    const std::size_t n = dst.size() / W;
    for (std::size_t k = 0; k < n; ++k) dst[k * W + l] = (*src[j])[k];
  }
  // inputs that do not depend on t are evaluated once per run: no road (zeros), and a reference
  // without blends and without velocity (x0 + (+-0) t is the same for every finite t >= 0)
  bool still = d.blends.empty();
  for (double v : d.ref_v0) still = still && v == 0.0;
  const_ref_[l] = still;
  const_road_[l] = d.road_kind == RoadKind::kNone;
  if (still) eval_reference(model_, d, 0.0, in_[1].data() + l, W);
  if (const_road_[l]) eval_road(model_, d, 0.0, in_[2].data() + l, W);
}

void LaneStepper::stage_inputs(Data* const* d, const unsigned char* active) {
  const int W = width_;
  for (int l = 0; l < W; ++l) {
    if (!active[l]) continue;  // an idle lane computes on its last inputs; nobody reads it
    if (!const_ref_[l]) eval_reference(model_, *d[l], t_[l], in_[1].data() + l, W);
    if (!const_road_[l]) eval_road(model_, *d[l], t_[l], in_[2].data() + l, W);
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
  for (int l = 0; l < W; ++l) {
    if (!want[l]) continue;
    const Data& dl = *d[l];
    t_[l] = dl.t;
    for (int i = 0; i < nx; ++i) x_[i * W + l] = dl.x[i];
    for (std::size_t i = 0; i < dl.hold.size(); ++i) in_[7][i * W + l] = dl.hold[i];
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
    // the zero-order hold samples the controller (scalar, as in `step`)
    if (!begin_step(model_, *d[l])) {
      eval_failed(*d[l], d[l]->t);
      continue;
    }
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
  // the lanes' state and constants of this step, interleaved; the step factors per element
  // ([i * W + l]: lane l's 0.5 h, h, h / 6), so each RK combination is one flat loop the
  // compiler vectorises
  double *hh = hv_[0].data(), *h1 = hv_[1].data(), *h6 = hv_[2].data();
  for (int l = 0; l < W; ++l) {
    if (!on[l]) continue;
    const Data& dl = *d[l];
    if (dl.dt != h_[l]) {  // a new run with another dt in this lane
      h_[l] = dl.dt;
      for (int i = 0; i < n; ++i) {
        hh[i * W + l] = 0.5 * dl.dt;
        h1[i * W + l] = dl.dt;
        h6[i * W + l] = dl.dt / 6.0;
      }
    }
    for (int i = 0; i < n; ++i) x_[i * W + l] = dl.x[i];
    for (std::size_t i = 0; i < dl.hold.size(); ++i) in_[7][i * W + l] = dl.hold[i];
  }
  // a failed lane call fails every lane of it at its step's start time
  auto fail_all = [&] {
    for (int l = 0; l < W; ++l)
      if (on[l]) eval_failed(*d[l], d[l]->t);
  };
  auto times = [&](double c) {
    for (int l = 0; l < W; ++l)
      if (on[l]) t_[l] = d[l]->t + c * d[l]->dt;
  };
  // `step`'s Eigen expressions element by element, every lane at once (idle lanes compute on
  // stale values nobody reads): out = a + (c h) b with c h from hv_
  const std::size_t N = static_cast<std::size_t>(n) * W;
  auto axpy = [N](double* out, const double* a, const double* c, const double* b) {
    for (std::size_t j = 0; j < N; ++j) out[j] = a[j] + c[j] * b[j];
  };
  double *x = x_.data(), *xs = xs_.data();
  double *k1 = k_[0].data(), *k2 = k_[1].data(), *k3 = k_[2].data(), *k4 = k_[3].data();
  switch (integ) {
    case Integrator::kRK4:
      times(0.0);
      if (!stage(d, on, true, x, k1)) return fail_all();
      axpy(xs, x, hh, k1);
      times(0.5);
      if (!stage(d, on, true, xs, k2)) return fail_all();
      axpy(xs, x, hh, k2);
      if (!stage(d, on, false, xs, k3)) return fail_all();  // the same time: same inputs
      axpy(xs, x, h1, k3);
      for (int l = 0; l < W; ++l)
        if (on[l]) t_[l] = d[l]->t + d[l]->dt;  // `step` passes t + h
      if (!stage(d, on, true, xs, k4)) return fail_all();
      // x += (h / 6) * (k1 + 2 k2 + 2 k3 + k4)
      for (std::size_t j = 0; j < N; ++j)
        x[j] = x[j] + h6[j] * (((k1[j] + 2.0 * k2[j]) + 2.0 * k3[j]) + k4[j]);
      break;
    case Integrator::kHeun:
      times(0.0);
      if (!stage(d, on, true, x, k1)) return fail_all();
      axpy(xs, x, h1, k1);
      for (int l = 0; l < W; ++l)
        if (on[l]) t_[l] = d[l]->t + d[l]->dt;
      if (!stage(d, on, true, xs, k2)) return fail_all();
      // x += (0.5 h) * (k1 + k2)
      for (std::size_t j = 0; j < N; ++j) x[j] = x[j] + hh[j] * (k1[j] + k2[j]);
      break;
    case Integrator::kSemiImplicitEuler: {
      times(0.0);
      if (!stage(d, on, true, x, k1)) return fail_all();
      const int nq = model_.nq;
      for (int l = 0; l < W; ++l) {  // per lane in its Data, as `step`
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
  for (int l = 0; l < W; ++l) {
    if (!on[l]) continue;
    double* xl = d[l]->x.data();
    for (int i = 0; i < n; ++i) xl[i] = x[i * W + l];
    end_step(model_, *d[l]);
  }
}

}  // namespace smic
