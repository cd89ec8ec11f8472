// smic: the lane stepper (see lanes.hpp).
#include "smic/lanes.hpp"

#include <stdexcept>
#include <string>

#include <Eigen/Core>

#include "smic/step.hpp"

namespace smic {
namespace {
using Vec = Eigen::Map<Eigen::VectorXd>;
const auto& kStageNames = kStageFunctions;  // model.hpp: the stage functions by variant
constexpr int kWidths[] = {2, 4, 8};
}  // namespace

std::vector<int> lane_widths(const Model& model) {
  std::vector<int> w;
  for (int width : kWidths) {
    bool all = true;  // every stage function the library holds (variant groups) has this form
    for (const char* n : kStageNames)
      all = all && (model.find(n) < 0 ||
                    model.find(std::string(n) + ".lanes" + std::to_string(width)) >= 0);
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
    const std::string name = std::string(kStageNames[v]) + ".lanes" + std::to_string(width);
    const int scalar = model.f_rhs[v];
    if (scalar < 0) continue;  // a variant group the library lacks: validate() refuses its runs
    fn_[v] = model.find(name);
    if (fn_[v] < 0)
      throw std::invalid_argument("model " + model.name + " has no lane form " + name +
                                  " (lane widths it carries: regenerate or compile it again)");
    const FunctionEntry& f = model.functions[fn_[v]];
    const FunctionEntry& s = model.functions[scalar];
    bool ok = f.n_in == 8 && f.n_out == 1 && s.n_in == 8 && f.out_rows[0] == width * model.nx;
    for (int i = 0; ok && i < 8; ++i) ok = f.in_sizes[i] == width * s.in_sizes[i];
    if (!ok) throw std::invalid_argument("model " + model.name + ": " + name +
                                         " does not take " + std::to_string(width) +
                                         " lanes of " + kStageNames[v] + "'s inputs");
  }
  const FunctionEntry& s = model.functions[model.f_init];  // the closed-loop inputs
  for (int i = 0; i < 8; ++i) in_[i].assign(static_cast<std::size_t>(width) * s.in_sizes[i], 0.0);
  out_.assign(static_cast<std::size_t>(width) * model.nx, 0.0);
  t_.assign(width, 0.0);
  ok_.assign(width, 0);
}

void LaneStepper::load(int l, const Data& d) {
  const int W = width_;
  const std::vector<double>* src[4] = {&d.p, &d.pm, &d.pc, &d.pe};
  for (int j = 0; j < 4; ++j) {
    std::vector<double>& dst = in_[3 + j];
    const std::size_t n = dst.size() / W;
    for (std::size_t k = 0; k < n; ++k) dst[k * W + l] = (*src[j])[k];
  }
}

bool LaneStepper::stage(Data* const* d, const unsigned char* active, const double* t, Buf x,
                        Buf k) {
  const int W = width_;
  const std::size_t nx = model_.nx;
  for (int l = 0; l < W; ++l) {
    if (!active[l]) continue;  // an idle lane computes on its last inputs; nobody reads it
    Data& dl = *d[l];
    eval_reference(model_, dl, t[l]);
    eval_road(model_, dl, t[l]);
    const double* xs = (dl.*x).data();
    for (std::size_t i = 0; i < nx; ++i) in_[0][i * W + l] = xs[i];
    for (std::size_t i = 0; i < dl.ref.size(); ++i) in_[1][i * W + l] = dl.ref[i];
    for (std::size_t i = 0; i < dl.road.size(); ++i) in_[2][i * W + l] = dl.road[i];
    for (std::size_t i = 0; i < dl.hold.size(); ++i) in_[7][i * W + l] = dl.hold[i];
  }
  const double* arg[8];
  for (int i = 0; i < 8; ++i) arg[i] = in_[i].data();
  double* res[1] = {out_.data()};
  if (model_.functions[fn_[variant_]].eval(arg, res, nullptr, nullptr, 0) != 0) return false;
  for (int l = 0; l < W; ++l) {
    if (!active[l]) continue;
    double* kd = (d[l]->*k).data();
    for (std::size_t i = 0; i < nx; ++i) kd[i] = out_[i * W + l];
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
  const Integrator integ = d[first]->integrator;
  // a failed lane call fails every lane of it at its step's start time
  auto fail_all = [&] {
    for (int l = 0; l < W; ++l)
      if (on[l]) eval_failed(*d[l], d[l]->t);
  };
  auto times = [&](double c) {
    for (int l = 0; l < W; ++l)
      if (on[l]) t_[l] = d[l]->t + c * d[l]->dt;
  };
  // the stage states and updates are `step`'s Eigen expressions, per lane (bitwise the same)
  auto each = [&](auto&& f) {
    for (int l = 0; l < W; ++l) {
      if (!on[l]) continue;
      Data& dl = *d[l];
      Vec x(dl.x.data(), n), xs(dl.xs.data(), n);
      Vec k1(dl.k1.data(), n), k2(dl.k2.data(), n), k3(dl.k3.data(), n), k4(dl.k4.data(), n);
      f(dl, dl.dt, x, xs, k1, k2, k3, k4);
    }
  };
  switch (integ) {
    case Integrator::kRK4:
      times(0.0);
      if (!stage(d, on, t_.data(), &Data::x, &Data::k1)) return fail_all();
      each([](Data&, double h, Vec& x, Vec& xs, Vec& k1, Vec&, Vec&, Vec&) {
        xs = x + (0.5 * h) * k1;
      });
      times(0.5);
      if (!stage(d, on, t_.data(), &Data::xs, &Data::k2)) return fail_all();
      each([](Data&, double h, Vec& x, Vec& xs, Vec&, Vec& k2, Vec&, Vec&) {
        xs = x + (0.5 * h) * k2;
      });
      if (!stage(d, on, t_.data(), &Data::xs, &Data::k3)) return fail_all();
      each([](Data&, double h, Vec& x, Vec& xs, Vec&, Vec&, Vec& k3, Vec&) { xs = x + h * k3; });
      for (int l = 0; l < W; ++l)
        if (on[l]) t_[l] = d[l]->t + d[l]->dt;  // `step` passes t + h
      if (!stage(d, on, t_.data(), &Data::xs, &Data::k4)) return fail_all();
      each([](Data&, double h, Vec& x, Vec&, Vec& k1, Vec& k2, Vec& k3, Vec& k4) {
        x += (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
      });
      break;
    case Integrator::kHeun:
      times(0.0);
      if (!stage(d, on, t_.data(), &Data::x, &Data::k1)) return fail_all();
      each([](Data&, double h, Vec& x, Vec& xs, Vec& k1, Vec&, Vec&, Vec&) { xs = x + h * k1; });
      for (int l = 0; l < W; ++l)
        if (on[l]) t_[l] = d[l]->t + d[l]->dt;
      if (!stage(d, on, t_.data(), &Data::xs, &Data::k2)) return fail_all();
      each([](Data&, double h, Vec& x, Vec&, Vec& k1, Vec& k2, Vec&, Vec&) {
        x += (0.5 * h) * (k1 + k2);
      });
      break;
    case Integrator::kSemiImplicitEuler: {
      times(0.0);
      if (!stage(d, on, t_.data(), &Data::x, &Data::k1)) return fail_all();
      const int nq = model_.nq;
      for (int l = 0; l < W; ++l) {
        if (!on[l]) continue;
        Data& dl = *d[l];
        const double h = dl.dt;
        Vec x(dl.x.data(), n), k1(dl.k1.data(), n), k2(dl.k2.data(), n);
        x.tail(n - nq) += h * k1.tail(n - nq);
        if (model_.velocity_is_qdot) {
          x.head(nq) += h * x.segment(nq, model_.nv);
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
          x.head(nq) += h * k2.head(nq);
        }
      }
      break;
    }
  }
  for (int l = 0; l < W; ++l)
    if (on[l]) end_step(model_, *d[l]);
}

}  // namespace smic
