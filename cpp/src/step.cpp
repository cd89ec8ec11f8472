// smic: the closed-loop right-hand side, THE step, and the recording run loop.
#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Core>

#include "smic/lanes.hpp"  // rhs_variant
#include "smic/step.hpp"

namespace smic {
namespace {
using Vec = Eigen::Map<Eigen::VectorXd>;
using CVec = Eigen::Map<const Eigen::VectorXd>;

// evaluate generated function `fi` with the closed-loop input convention
bool call_cl(const Model& model, Data& d, int fi, const double* x, double* out0, double* out1) {
  const FunctionEntry& f = model.functions[fi];
  const double** arg = d.arg.data();
  arg[0] = x;
  arg[1] = d.ref.data();
  arg[2] = d.road.data();
  arg[3] = d.p.data();
  arg[4] = d.pm.data();
  arg[5] = d.pc.data();
  arg[6] = d.pe.data();
  arg[7] = d.hold.data();
  d.res[0] = out0;
  if (f.n_out > 1) d.res[1] = out1;
  return f.eval(arg, d.res.data(), d.iw.data(), d.w.data(), 0) == 0;
}

// flag the first non-finite or out-of-bound component of x
Status check_state(const Model& model, Data& d) {
  const double* x = d.x.data();
  // one comparison per component on the good path (the lane stepper checks W lanes so)
  const double bound = checked_bound(d);
  for (int i = 0; i < model.nx; ++i) {
    if (std::abs(x[i]) <= bound) continue;
    d.fail_index = i;
    d.fail_value = x[i];
    return std::isfinite(x[i]) ? Status::kStateBound : Status::kNonFinite;
  }
  return Status::kOk;
}

// Position/velocity limits on [q, v] (LimitMode kWarn/kStop): here, in the step, rather than in
// the generated code, because it is a comparison of the state with constant bounds that needs
// no model terms, and the warn mode keeps a running worst excess across steps, which a pure
// generated function cannot.  Allocation-free; with kOff the caller skips it (one branch).
Status check_limits(const Model& model, Data& d) {
  const double* x = d.x.data();
  const int n = model.nq + model.nv;
  bool outside = false;
  for (int i = 0; i < n; ++i) {
    const double lo = d.limit_lower[i], hi = d.limit_upper[i];
    const double bound = x[i] < lo ? lo : (x[i] > hi ? hi : x[i]);
    if (bound == x[i]) continue;  // inside (or on) the limits
    const double excess = std::abs(x[i] - bound);
    if (!outside && d.limit_first_time < 0.0) d.limit_first_time = d.t;
    outside = true;
    if (d.limit_index < 0 || excess > std::abs(d.limit_value - d.limit_bound)) {
      d.limit_index = i;
      d.limit_value = x[i];
      d.limit_bound = bound;
      d.limit_time = d.t;
    }
    if (d.limits == LimitMode::kStop) {
      d.fail_index = i;
      d.fail_value = x[i];
      return Status::kLimitExceeded;
    }
  }
  if (outside) ++d.limit_steps;
  return Status::kOk;
}
}  // namespace

// The time inputs of a stage at t: the reference and (unless the road is off: reset wrote its
// zeros) the road input
static void eval_inputs(const Model& model, Data& d, double t) {
  eval_reference(model, d, t);
  if (d.road_kind != RoadKind::kNone) eval_road(model, d, t);
}

// One RK stage k = f(t, x) with the run's stage function; `same_time`: the inputs at t are
// already in d.ref / d.road (RK4's second and third stages share t + h/2)
static inline bool stage(const Model& model, Data& d, double t, bool same_time,
                         const double* x, double* k) {
  if (!same_time) eval_inputs(model, d, t);
  return call_cl(model, d, d.f_stage >= 0 ? d.f_stage : model.f_rhs[rhs_variant(d)], x, k,
                 nullptr);
}

bool rhs(const Model& model, Data& d, double t, const double* x, double* xdot, double* aux) {
  eval_inputs(model, d, t);
  const int v = rhs_variant(d);
  // the recorded twin is the general variant's: a specialisation has the same values
  if (aux) return call_cl(model, d, model.f_rhs_aux[v], x, xdot, aux);
  return call_cl(model, d, d.f_stage >= 0 ? d.f_stage : model.f_rhs[v], x, xdot, nullptr);
}

int stage_function(const Model& model, Data& d) {
  const int v = rhs_variant(d);
  if (!d.specialise) return model.f_rhs[v];
  for (const Specialisation& s : model.specialisations) {
    if (s.parent != v) continue;
    const FunctionEntry& f = model.functions[s.f_holds];
    double ok = 0.0;
    const double** arg = d.arg.data();
    arg[0] = d.pc.data();
    d.res[0] = &ok;
    if (f.eval(arg, d.res.data(), d.iw.data(), d.w.data(), 0) == 0 && ok == 1.0) return s.f_stage;
  }
  return model.f_rhs[v];
}

void reset(const Model& model, Data& d, const double* x0) {
  const int nqv = model.nq + model.nv, m = model.m;
  for (int i = 0; i < nqv; ++i) d.x[i] = x0[i];
  for (int i = nqv; i < model.nx; ++i) d.x[i] = 0.0;
  d.t = 0.0;
  d.nstep = 0;
  d.status = Status::kOk;
  d.fail_step = -1;
  d.fail_index = -1;
  d.fail_value = 0.0;
  d.fail_time = 0.0;
  d.limit_index = -1;
  d.limit_value = d.limit_bound = d.limit_time = 0.0;
  d.limit_first_time = -1.0;
  d.limit_steps = 0;
  d.hold.assign(1 + model.nslow, 0.0);
  d.f_stage = stage_function(model, d);
  if (d.control == ControlMode::kFixed) {
    d.hold[0] = 1.0;
    for (int i = 0; i < model.nslow; ++i) d.hold[1 + i] = d.u_fixed[i];
  }
  // start on the sliding surface: Z_c(0) = -F2^-1 (e_dot(0) + F1 e(0))
  eval_reference(model, d, 0.0);
  eval_road(model, d, 0.0);  // also the zeros a run without road input keeps (eval_inputs)
  // d.k1 (nx >= m) is scratch between steps
  if (!call_cl(model, d, model.f_init, d.x.data(), d.k1.data(), nullptr)) {
    d.status = Status::kInitError;  // `run` then takes no step and records nothing
    d.fail_step = 0;
    return;
  }
  for (int i = 0; i < m; ++i) d.x[nqv + i] = d.k1[i];
}

// The RK combinations stay scalar: the stage functions write k with 8-byte stores, and a
// vectorised loop reading it right after with 16-byte loads stalls on every failed
// store-to-load forward (perf: the three loops were most of `step`'s own time).  The same
// operations element by element either way, so the same bits.
#if defined(__GNUC__) && !defined(__clang__)
#define SMIC_SCALAR_LOOPS __attribute__((optimize("no-tree-vectorize")))
#else
#define SMIC_SCALAR_LOOPS
#endif

SMIC_SCALAR_LOOPS Status step(const Model& model, Data& d) {
  const int n = model.nx;
  const double h = d.dt, t = d.t;
  if (!begin_step(model, d)) goto eval_error;
  {
    Vec x(d.x.data(), n), xs(d.xs.data(), n);
    Vec k1(d.k1.data(), n), k2(d.k2.data(), n), k3(d.k3.data(), n), k4(d.k4.data(), n);
    switch (d.integrator) {
      case Integrator::kRK4: {
        // plain loops with Eigen's element-wise order (the same bits): no expression set-up
        // on these short vectors
        double *X = d.x.data(), *XS = d.xs.data();
        double *K1 = d.k1.data(), *K2 = d.k2.data(), *K3 = d.k3.data(), *K4 = d.k4.data();
        const double h2 = 0.5 * h, h6 = h / 6.0;
        if (!stage(model, d, t, false, X, K1)) goto eval_error;
        for (int i = 0; i < n; ++i) XS[i] = X[i] + h2 * K1[i];
        if (!stage(model, d, t + h2, false, XS, K2)) goto eval_error;
        for (int i = 0; i < n; ++i) XS[i] = X[i] + h2 * K2[i];
        if (!stage(model, d, t + h2, true, XS, K3)) goto eval_error;
        for (int i = 0; i < n; ++i) XS[i] = X[i] + h * K3[i];
        if (!stage(model, d, t + h, false, XS, K4)) goto eval_error;
        for (int i = 0; i < n; ++i) X[i] += h6 * (((K1[i] + 2.0 * K2[i]) + 2.0 * K3[i]) + K4[i]);
        break;
      }
      case Integrator::kHeun:
        if (!rhs(model, d, t, d.x.data(), d.k1.data(), nullptr)) goto eval_error;
        xs = x + h * k1;
        if (!rhs(model, d, t + h, d.xs.data(), d.k2.data(), nullptr)) goto eval_error;
        x += (0.5 * h) * (k1 + k2);
        break;
      case Integrator::kSemiImplicitEuler: {
        if (!rhs(model, d, t, d.x.data(), d.k1.data(), nullptr)) goto eval_error;
        const int nq = model.nq;
        // velocities (and controller states) first, then positions with the new velocities
        x.tail(n - nq) += h * k1.tail(n - nq);
        if (model.velocity_is_qdot) {
          x.head(nq) += h * x.segment(nq, model.nv);
        } else {  // q' = S(q) v at (q_n, v_{n+1}) with the generated qdot (not the whole rhs)
          const FunctionEntry& f = model.functions[model.f_qdot];
          const double** arg = d.arg.data();
          arg[0] = d.x.data();
          arg[1] = d.x.data() + nq;
          arg[2] = d.p.data();
          d.res[0] = d.k2.data();
          if (f.eval(arg, d.res.data(), d.iw.data(), d.w.data(), 0) != 0) goto eval_error;
          x.head(nq) += h * k2.head(nq);
        }
        break;
      }
    }
  }
  return end_step(model, d);
eval_error:
  return eval_failed(d, t);
}

bool begin_step(const Model& model, Data& d) {
  const int nz0 = model.nq + model.nv, nz = 2 * model.m;  // [Z_c, I_s] = x[nz0, nz0 + nz)
  // zero-order hold: a sampled-data controller.  At the start of every hold period it reads the
  // state, holds its torque, and advances its own states [Z_c, I_s] once by forward Euler over
  // the period T = hold_every dt with the sampled rates; the plant's integrator does not move
  // them (a digital controller sees no intra-period states).  smic.export_controller's C mirrors
  // exactly this (docs/deploy.md).
  if (d.control == ControlMode::kZeroOrderHold && d.nstep % d.hold_every == 0) {
    d.hold[0] = 0.0;
    if (!rhs(model, d, d.t, d.x.data(), d.k1.data(), d.aux.data())) return false;
    d.hold[0] = 1.0;
    for (int i = 0; i < model.nslow; ++i) d.hold[1 + i] = d.aux[model.aux_u + i];
    const double period = d.hold_every * d.dt;
    for (int i = 0; i < nz; ++i) d.z_held[i] = d.x[nz0 + i] + period * d.k1[nz0 + i];
  }
  return true;
}

Status end_step(const Model& model, Data& d) {
  const int nz0 = model.nq + model.nv, nz = 2 * model.m;
  if (d.control == ControlMode::kZeroOrderHold)  // the held controller states (begin_step)
    for (int i = 0; i < nz; ++i) d.x[nz0 + i] = d.z_held[i];
  advance_clock(d);
  d.status = check_state(model, d);
  if (d.status == Status::kOk && d.limits != LimitMode::kOff) d.status = check_limits(model, d);
  if (d.status != Status::kOk) {
    d.fail_step = d.nstep;
    d.fail_time = d.t;
  }
  return d.status;
}

Status eval_failed(Data& d, double t) {
  d.status = Status::kEvalError;
  d.fail_step = d.nstep;
  d.fail_time = t;
  return d.status;
}

bool sample_state(const Model& model, Data& d, SampleSink& sink) {
  // aux into d.aux with d.k4 as the (unused) derivative: both are scratch between steps
  // the state itself first (a non-finite initial state is caught before any step), then the
  // outputs: nothing non-finite is ever handed to the sink
  if (d.nstep == 0 && ((d.status = check_state(model, d)) != Status::kOk ||
                       (d.limits != LimitMode::kOff &&
                        (d.status = check_limits(model, d)) != Status::kOk))) {
    d.fail_step = 0;
    d.fail_time = d.t;
    return true;
  }
  if (!rhs(model, d, d.t, d.x.data(), d.k4.data(), d.aux.data())) return false;
  take_sample(model, d, sink);
  return true;
}

void take_sample(const Model& model, Data& d, SampleSink& sink) {
  // a finite state can still give a non-finite output (e.g. energy of a huge state)
  for (int j = 0; j < model.naux; ++j) {
    if (!std::isfinite(d.aux[j])) {
      d.status = Status::kNonFinite;
      d.fail_step = d.nstep;
      d.fail_time = d.t;
      d.fail_index = model.nx + j;
      d.fail_value = d.aux[j];
      return;  // not an evaluation error: the caller stops on the status
    }
  }
  // the damped pseudo-inverse delivers only r = s^2 / (s^2 + k_m) of the commanded task motion
  // in the worst direction: below the configured ratio the run stops (a singular J with
  // k_m = 0 has r = 0)
  if (d.min_dls_ratio > 0.0) {
    const double s = d.aux[model.aux_sigma_min], s2 = s * s;
    const double den = s2 + d.pc[model.pc_k_m];
    const double r = den > 0.0 ? s2 / den : 0.0;
    if (r < d.min_dls_ratio) {
      d.status = Status::kIllConditioned;
      d.fail_step = d.nstep;
      d.fail_time = d.t;
      d.fail_index = model.nx + model.aux_sigma_min;
      d.fail_value = s;
      return;
    }
  }
  sink(d.t, d.x.data(), d.aux.data());
}

std::int64_t run(const Model& model, Data& d, std::int64_t nsteps, int sample_every,
                 SampleSink& sink, const std::atomic<bool>* cancel, StopPoll* poll) {
  std::int64_t samples = 0;
  if (d.status != Status::kOk) return 0;  // e.g. kInitError from reset
  auto sample = [&]() -> bool {
    if (!sample_state(model, d, sink)) return false;
    if (d.status == Status::kOk) ++samples;  // handed to the sink
    return true;
  };
  if (!sample()) {
    d.status = Status::kEvalError;
    d.fail_step = 0;
    return samples;
  }
  for (std::int64_t s = 1; s <= nsteps && d.status == Status::kOk; ++s) {
    if ((s & 63) == 0 &&
        ((cancel && cancel->load(std::memory_order_relaxed)) || (poll && (*poll)())))
      break;
    if (step(model, d) != Status::kOk) break;
    if (s % sample_every == 0 && !sample()) {
      d.status = Status::kEvalError;
      d.fail_step = s;
      break;
    }
  }
  return samples;
}

namespace {
// writes the samples row-major into a caller-owned buffer (extra samples are dropped)
class Recorder final : public SampleSink {
 public:
  Recorder(const Model& model, double* tout, double* out, std::int64_t capacity)
      : nx_(model.nx), naux_(model.naux), tout_(tout), out_(out), capacity_(capacity) {}
  void operator()(double t, const double* x, const double* aux) override {
    if (rows_ >= capacity_) return;
    double* row = out_ + rows_ * (nx_ + naux_);
    for (int i = 0; i < nx_; ++i) row[i] = x[i];
    for (int i = 0; i < naux_; ++i) row[nx_ + i] = aux[i];
    tout_[rows_++] = t;
  }
  std::int64_t rows() const { return rows_; }

 private:
  int nx_, naux_;
  double* tout_;
  double* out_;
  std::int64_t capacity_, rows_ = 0;
};
}  // namespace

std::int64_t simulate(const Model& model, Data& d, std::int64_t nsteps, int record_every,
                      double* tout, double* out, std::int64_t capacity, StopPoll* poll) {
  Recorder rec(model, tout, out, capacity);
  run(model, d, nsteps, record_every, rec, nullptr, poll);
  return rec.rows();
}

}  // namespace smic
