// smic: the closed-loop step and the run loop built on it.
#pragma once

#include <algorithm>
#include <atomic>
#include <cstdint>
#include <limits>

#include "smic/data.hpp"
#include "smic/model.hpp"

namespace smic {

/// Closed-loop right-hand side at (t, x): writes xdot (nx); aux (naux) too when non-null.
/// Returns false if the generated function reported an error.
bool rhs(const Model& model, Data& data, double t, const double* x, double* xdot, double* aux);

/// Index of the generated stage function the RK stages of this run call: the first of the
/// model's specialisations of the run's variant (plant, nominal) whose `*_holds(pc)` is 1, else
/// the variant's general function (always it when `data.specialise` is false).  `reset` stores
/// it in `data.f_stage`.
int stage_function(const Model& model, Data& data);

/// Set the initial state: `x0` holds [q, qd] (2 nq); the compensator starts on the sliding
/// surface (Z_c(0) = -F2^-1(e_dot + F1 e), docs/method.md §1.10) and I_s(0) = 0.  Resets time
/// and status, picks the stage function (stage_function); if cl_init reports an error the status is kInitError (fail_step 0) and `run`
/// takes no step.
void reset(const Model& model, Data& data, const double* x0);

/// Advance `data` by one step of `data.dt` with `data.integrator`.  THE step: every path
/// (single run, batch, benchmarks) calls this.  No heap allocation.  On failure the state is left
/// at the failed value and `data.status` says why; the caller stops.
Status step(const Model& model, Data& data);

/// The parts of `step` around the integrator, shared with the lane stepper (lanes.hpp) so both
/// take the same operations: `begin_step` samples the zero-order hold (false: evaluation
/// error), `end_step` advances n and t = n h and checks the state, `eval_failed` records an
/// evaluation error at time t.
bool begin_step(const Model& model, Data& data);
/// The bound `end_step` checks |x_i| against: state_bound capped at the largest double, so
/// that an infinite state never passes an infinite bound (NaN fails every comparison).
inline double checked_bound(const RunOptions& opts) {
  return std::min(opts.state_bound, std::numeric_limits<double>::max());
}
/// The clock of `end_step`: n += 1, t = n h (not a running sum: no drift over long runs).
inline void advance_clock(Data& data) {
  data.nstep += 1;
  data.t = data.nstep * data.dt;
}
Status end_step(const Model& model, Data& data);
Status eval_failed(Data& data, double t);

/// Receives the samples of a run: time, state x (nx) and aux channels (naux) at that time.
/// The pointers are valid only during the call.
class SampleSink {
 public:
  virtual ~SampleSink() = default;
  virtual void operator()(double t, const double* x, const double* aux) = 0;
};

/// One sample of THE run loop at the current step: checks the state (step 0) and the aux
/// channels (finite, DLS ratio), sets the failure status if they fail (then nothing reaches the
/// sink), else hands [x, aux] to `sink`.  Returns false on an evaluation error.
bool sample_state(const Model& model, Data& data, SampleSink& sink);
/// The second half of `sample_state` after the aux evaluation (data.aux holds the channels at
/// data.t): the aux checks, then the sink.  The lane stepper evaluates aux for W runs at once.
void take_sample(const Model& model, Data& data, SampleSink& sink);

/// Polled by `run` every 64 steps when given (smic.simulate: Ctrl-C); returning true stops
/// the run early, like `cancel`.  It sees no Data: polling never changes the steps.
class StopPoll {
 public:
  virtual ~StopPoll() = default;
  virtual bool operator()() = 0;
};

/// THE run loop (single runs and batches): `nsteps` steps of `step`, sampling [x, aux] at t = 0
/// and every `sample_every` steps into `sink`.  Stops at the first failure (the failing state
/// is not sampled; data.fail_* say where; an aux evaluation error sets kEvalError at that
/// step; a non-finite aux channel kNonFinite and, with data.min_dls_ratio > 0, a DLS ratio
/// below it kIllConditioned, both at the sampled step, which is then not handed on).  A Data
/// whose status is not kOk on entry (kInitError from reset) is left as is: no step, no sample.
/// If `cancel` is non-null it is polled every 64 steps and the run stops early when it
/// is set (status stays kOk, data.nstep < nsteps); so does a `poll` that returns true.
/// Returns the number of samples taken.
std::int64_t run(const Model& model, Data& data, std::int64_t nsteps, int sample_every,
                 SampleSink& sink, const std::atomic<bool>* cancel = nullptr,
                 StopPoll* poll = nullptr);

/// Run `nsteps` steps, recording [x, aux] every `record_every` steps (and the initial state)
/// into `out` (row-major, capacity rows of model.nchan()), times into `tout`: `run` with a
/// recorder.  Returns the number of rows written.  Stops at the first failure (the failing
/// state is not recorded; data.fail_* say where), or early when `poll` returns true.
std::int64_t simulate(const Model& model, Data& data, std::int64_t nsteps, int record_every,
                      double* tout, double* out, std::int64_t capacity,
                      StopPoll* poll = nullptr);

/// Rows `simulate` writes for a run of `nsteps` recorded every `record_every` steps.
inline std::int64_t record_rows(std::int64_t nsteps, int record_every) {
  return nsteps / record_every + 1;
}

}  // namespace smic
