// smic: mutable per-run workspace (state, parameters, references, buffers, recorder, status).
#pragma once

#include <cstdint>
#include <vector>

#include "smic/model.hpp"
#include "smic/run_options.hpp"

namespace smic {

/// Everything that changes during or between runs.  Made from a Model with `make_data`.
/// The configuration part (set before a run, not written by step) IS the run's RunOptions.
struct Data : RunOptions {
  // ---- state (written by step) ----
  double t = 0.0;           // time [s]
  std::int64_t nstep = 0;   // steps taken
  std::vector<double> x;    // closed-loop state [q, qd, Z_c, I_s] (nx)
  std::vector<double> hold; // [w_hold, u_hold] applied-torque override (1 + nu)
  std::vector<double> z_held;  // zero-order hold: the controller's [Z_c, I_s] of this period (2 m)
  int f_stage = -1;  // the stage function of this run (reset: stage_function); -1: the variant's

  // ---- status (written by step) ----
  Status status = Status::kOk;
  std::int64_t fail_step = -1;  // step index at which the run failed
  double fail_time = 0.0;       // time of the failed state [s]
  int fail_index = -1;          // channel that failed: state component (< nx) or nx + aux index
  double fail_value = 0.0;      // its value

  // ---- limits (LimitMode kWarn / kStop; written by step) ----
  int limit_index = -1;         // state component of the worst excess so far (-1: none)
  double limit_value = 0.0;     // its value at the worst excess
  double limit_bound = 0.0;     // the bound it exceeded
  double limit_time = 0.0;      // time of the worst excess [s]
  double limit_first_time = -1.0;  // first time any limit was exceeded [s] (-1: never)
  std::int64_t limit_steps = 0;    // states (steps) outside the limits

  // ---- scratch (sized by make_data; never reallocated in step) ----
  std::vector<double> k1, k2, k3, k4, xs;  // stage derivatives and stage state (nx)
  std::vector<double> ref;                 // [x_d, x_d_dot, x_d_ddot, F_d] (4 m)
  std::vector<double> road;                // [u_r, u_r_dot, u_r_ddot] (3 ny)
  std::vector<double> aux;                 // aux channels (naux)
  std::vector<const double*> arg;          // CasADi argument pointers
  std::vector<double*> res;                // CasADi result pointers
  std::vector<int> iw;                     // CasADi integer work
  std::vector<double> w;                   // CasADi real work
};

/// Allocate a Data for `model` with the model's defaults (parameters from the manifest are set
/// by the caller; vectors are sized and zeroed here).
Data make_data(const Model& model);

/// Throws std::invalid_argument if a Data does not match its model (`validate` of its
/// options, the state size).
void check(const Model& model, const Data& data);

/// Copy `opts` into the configuration part of `data` (vectors keep their capacity when the
/// sizes match, so a worker's Data is reused without reallocation).  Validates first.
/// @throws std::invalid_argument as `validate`.
void configure(const Model& model, const RunOptions& opts, Data& data);

/// `make_data` + `configure`: a fresh Data for one run of `opts`.
Data make_run_data(const Model& model, const RunOptions& opts);

/// Evaluate the references x_d, x_d_dot, x_d_ddot (and F_d) at time t into `data.ref`.
void eval_reference(const Model& model, Data& data, double t);
/// Evaluate u_r, u_r_dot, u_r_ddot at time t into `data.road`.
void eval_road(const Model& model, Data& data, double t);
/// The same into out[i * stride] (the lane stepper: stride W into its interleaved inputs).
void eval_reference(const Model& model, const RunOptions& opts, double t, double* out,
                    int stride);
void eval_road(const Model& model, const RunOptions& opts, double t, double* out, int stride);
/// The blends' part of `eval_reference`: adds each of `opts.blends` active at t to the
/// x_d, x_d_dot, x_d_ddot already in out[i * stride] (their base x0 + v0 t, v0, 0), in the
/// blends' order.  The lane stepper writes the base of W lanes at once, then this per lane.
void add_blends(const Model& model, const RunOptions& opts, double t, double* out, int stride);

}  // namespace smic
