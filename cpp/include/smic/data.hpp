// smic: mutable per-run workspace (state, parameters, references, buffers, recorder, status).
#pragma once

#include <cstdint>
#include <vector>

#include "smic/model.hpp"

namespace smic {

/// Outcome of a step or a run.  Values are stable (they appear in results and batch tables).
enum class Status : int {
  kOk = 0,          ///< running / finished normally
  kNonFinite = 1,   ///< a state component became NaN or Inf
  kStateBound = 2,  ///< a state component left |x_i| <= state_bound
  kEvalError = 3,   ///< a generated function returned an error code
  kIllConditioned = 4,  ///< at a sample, the DLS ratio s^2/(s^2 + k_m) of the task Jacobian
                        ///< (s = aux channel jac.sigma_min) fell below Data::min_dls_ratio
};

/// Human-readable name of a status.
const char* to_string(Status s);

/// Fixed-step integration schemes.
enum class Integrator : int {
  kRK4 = 0,               ///< classical Runge-Kutta, 4 stages (default)
  kHeun = 1,              ///< explicit trapezoid (RK2), 2 stages
  kSemiImplicitEuler = 2  ///< symplectic Euler: velocities first, positions with the new ones
};

/// How the applied torque is formed.
enum class ControlMode : int {
  kContinuous = 0,  ///< controller evaluated at every integrator stage
  kZeroOrderHold = 1,  ///< controller sampled every `hold_every` steps and held
  kFixed = 2,          ///< a constant torque `u_fixed` (open loop / passive runs)
};

/// Reference profile of one task row: x0 + v0 t + sum_j dv_j T_j [Si(u_j) + max(u_j - 1, 0)],
/// u_j = (t - t_j)/T_j clipped to [0, 1], Si(u) = 2.5u^4 - 3u^5 + u^6 (C^2 velocity blends).
/// A position move adds dx S(u) (rest-to-rest quintic) instead.
struct Blend {
  int row;       // task row
  double t0;     // blend start [s]
  double dv;     // velocity change [row unit / s] (position change for a move)
  double T;      // blend duration [s] (> 0)
  int kind = 0;  // 0: velocity blend, 1: position move
};

/// Road input u_r(t) (same for every flexible coordinate, scaled by `road_amp`).
enum class RoadKind : int { kNone = 0, kStep = 1, kSine = 2 };

/// Everything that changes during or between runs.  Made from a Model with `make_data`.
struct Data {
  // ---- configuration (set before a run; not written by step) ----
  std::vector<double> p;       // plant parameters (np)
  std::vector<double> pm;      // controller's model parameters (np)
  std::vector<double> pc;      // packed controller parameters (npc)
  std::vector<double> pe;      // environment parameters (npe)
  std::vector<double> ref_x0;  // reference offsets x0 per task row (m)
  std::vector<double> ref_v0;  // reference initial velocities per task row (m)
  std::vector<Blend> blends;   // velocity blends of all rows
  std::vector<double> F_d;     // desired task force (m)
  RoadKind road_kind = RoadKind::kNone;
  std::vector<double> road_amp;  // amplitude per flexible coordinate (ny) [m]
  double road_t0 = 0.0;          // step time / sine start [s]
  double road_freq = 0.0;        // sine frequency [Hz]
  double dt = 2e-4;              // step [s]
  Integrator integrator = Integrator::kRK4;
  PlantVariant plant = PlantVariant::kFlexible;
  bool nominal = false;  // controller model = plant and y_k = y: use the fused nominal variant
  ControlMode control = ControlMode::kContinuous;
  int hold_every = 1;             // ZOH period in steps
  std::vector<double> u_fixed;    // torque for ControlMode::kFixed (nu)
  double state_bound = 1e6;       // divergence bound on |x_i|
  // ill-conditioned task Jacobian (Status::kIllConditioned), checked at every sample: stop when
  // r = s^2 / (s^2 + k_m) < min_dls_ratio, s = aux[dls_sigma] (jac.sigma_min), k_m = pc[dls_k_m]
  double min_dls_ratio = 0.0;  // in [0, 1); 0: off
  int dls_sigma = -1;          // aux index of jac.sigma_min (needed when min_dls_ratio > 0)
  int dls_k_m = -1;            // index of k_m in pc (needed when min_dls_ratio > 0)

  // ---- state (written by step) ----
  double t = 0.0;           // time [s]
  std::int64_t nstep = 0;   // steps taken
  std::vector<double> x;    // closed-loop state [q, qd, Z_c, I_s] (nx)
  std::vector<double> hold; // [w_hold, u_hold] applied-torque override (1 + nu)

  // ---- status (written by step) ----
  Status status = Status::kOk;
  std::int64_t fail_step = -1;  // step index at which the run failed
  double fail_time = 0.0;       // time of the failed state [s]
  int fail_index = -1;          // channel that failed: state component (< nx) or nx + aux index
  double fail_value = 0.0;      // its value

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

/// Throws std::invalid_argument if a Data does not match its model (sizes).
void check(const Model& model, const Data& data);

/// Evaluate the references x_d, x_d_dot, x_d_ddot (and F_d) at time t into `data.ref`.
void eval_reference(const Model& model, Data& data, double t);
/// Evaluate u_r, u_r_dot, u_r_ddot at time t into `data.road`.
void eval_road(const Model& model, Data& data, double t);

}  // namespace smic
