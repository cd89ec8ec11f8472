// smic: the options of one run -- THE contract between the Python layer and the core.
//
// Every per-run input is a field of `RunOptions`, declared once here and listed once in
// `for_each_field`; the pybind11 binding (`smic._core.RunOptions`), the text serialisation
// (C++ test case files, the bench fixture), the size checks and `Data` itself (a `Data` IS a
// `RunOptions` plus its state and scratch) all go through that list.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "smic/model.hpp"

namespace smic {

/// Outcome of a step or a run.  Values are stable (they appear in results and batch tables).
enum class Status : int {
  kOk = 0,              ///< running / finished normally
  kNonFinite = 1,       ///< a state component became NaN or Inf
  kStateBound = 2,      ///< a state component left |x_i| <= state_bound
  kEvalError = 3,       ///< a generated function returned an error code
  kIllConditioned = 4,  ///< at a sample, the DLS ratio s^2/(s^2 + k_m) of the task Jacobian
                        ///< (s = aux channel jac.sigma_min) fell below min_dls_ratio
  kInitError = 5,       ///< cl_init (the compensator's initial state Z_c(0)) returned an error
  kLimitExceeded = 6,   ///< with LimitMode::kStop, a coordinate or velocity left its limits
                        ///< [limit_lower, limit_upper] (fail_index the state component)
  kCancelled = 100,     ///< a batch run stopped by cancellation (or never started)
};

/// Human-readable description of a status ("state bound exceeded", ...).
const char* to_string(Status s);

/// Fixed-step integration schemes.
enum class Integrator : int {
  kRK4 = 0,               ///< classical Runge-Kutta, 4 stages (default)
  kHeun = 1,              ///< explicit trapezoid (RK2), 2 stages
  kSemiImplicitEuler = 2  ///< symplectic Euler: velocities first, positions with the new ones
};

/// How the applied torque is formed.
enum class ControlMode : int {
  kContinuous = 0,     ///< controller evaluated at every integrator stage
  kZeroOrderHold = 1,  ///< controller sampled every `hold_every` steps and held
  kFixed = 2,          ///< a constant torque `u_fixed` (open loop / passive runs)
};

/// What a run does when a coordinate or velocity leaves [limit_lower, limit_upper].
enum class LimitMode : int {
  kOff = 0,   ///< no check (the fast path: one branch per step)
  kWarn = 1,  ///< keep running; Data::limit_* record the worst excess (Python: LimitWarning)
  kStop = 2,  ///< stop with Status::kLimitExceeded at the first step outside the limits
};

/// Road input u_r(t) (same for every flexible coordinate, scaled by `road_amp`).
enum class RoadKind : int { kNone = 0, kStep = 1, kSine = 2 };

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

/// Every input of one run.  Defaults are those of a fresh `Data` (sizes 0: `make_data` sizes
/// the vectors for a model).
struct RunOptions {
  std::vector<double> p;       ///< plant parameters (np), the manifest's p layout
  std::vector<double> pm;      ///< controller's model parameters (np)
  std::vector<double> pc;      ///< packed controller parameters (npc)
  std::vector<double> pe;      ///< environment parameters (npe)
  std::vector<double> ref_x0;  ///< reference offsets x0 per task row (m) [row units]
  std::vector<double> ref_v0;  ///< reference initial velocities per task row (m) [row units/s]
  std::vector<Blend> blends;   ///< velocity blends / position moves of all rows
  std::vector<double> F_d;     ///< desired task force (m) [N]
  RoadKind road_kind = RoadKind::kNone;
  std::vector<double> road_amp;  ///< road amplitude per flexible coordinate (ny) [m]
  double road_t0 = 0.0;          ///< step time / sine start [s]
  double road_freq = 0.0;        ///< sine frequency [Hz]
  std::vector<double> x0;        ///< initial [q, v] (nq + nv)
  double dt = 2e-4;              ///< step [s] (finite, > 0)
  std::int64_t nsteps = 0;       ///< steps of the run (>= 0)
  int record_every = 1;          ///< sampling period of the recorder / metrics [steps] (>= 1)
  Integrator integrator = Integrator::kRK4;
  PlantVariant plant = PlantVariant::kFlexible;
  ControlMode control = ControlMode::kContinuous;
  int hold_every = 1;            ///< zero-order-hold period [steps] (>= 1)
  std::vector<double> u_fixed;   ///< torque for ControlMode::kFixed (nslow) [N or N m]
  double state_bound = 1e6;      ///< divergence bound on |x_i| (> 0)
  bool nominal = false;  ///< controller model = plant and y_k = y: use the fused nominal variant
  /// run the stages with the model's first build-time specialisation of the variant whose
  /// assumptions hold for pc (bitwise the same trajectory; false: always the general variant)
  bool specialise = true;
  /// ill-conditioned task Jacobian check (Status::kIllConditioned) at every sample: stop when
  /// r = s^2 / (s^2 + k_m) < min_dls_ratio; in [0, 1), 0: off
  double min_dls_ratio = 0.0;
  /// position and velocity limits, checked on the state after every step (and the initial one)
  LimitMode limits = LimitMode::kOff;
  std::vector<double> limit_lower;  ///< lower bounds of [q, v] (nq + nv, -inf: none); empty if off
  std::vector<double> limit_upper;  ///< upper bounds of [q, v] (nq + nv, +inf: none); empty if off
};

/// The size a vector field must have for a model.
enum class FieldSize { kScalar, kNp, kNpc, kNpe, kM, kNy, kNslow, kNqNv, kAny };

/// Its value for `model` (-1 for kScalar / kAny).
int field_size(const Model& model, FieldSize s);

/// THE list of the fields: `visit(name, &RunOptions::field, size, doc)` for each, in order.
/// Adding an input means adding it to the struct and here; nothing else lists fields.
template <class Visitor>
void for_each_field(Visitor&& visit) {
  using O = RunOptions;
  using S = FieldSize;
  visit("p", &O::p, S::kNp, "plant parameters (np), the model's p layout");
  visit("pm", &O::pm, S::kNp, "parameters of the controller's model (np)");
  visit("pc", &O::pc, S::kNpc, "packed controller parameters (npc), the pc layout");
  visit("pe", &O::pe, S::kNpe, "environment parameters (npe), the pe layout");
  visit("ref_x0", &O::ref_x0, S::kM, "reference offset per task row (m) [row unit]");
  visit("ref_v0", &O::ref_v0, S::kM, "reference initial velocity per task row (m) [row unit/s]");
  visit("blends", &O::blends, S::kAny,
        "reference blends (nblend, 5): row, t0 [s], dv [row unit/s or row unit], T [s], "
        "kind (0 velocity blend, 1 position move)");
  visit("F_d", &O::F_d, S::kM, "desired task force per row (m) [N]");
  visit("road_kind", &O::road_kind, S::kScalar, "road input profile (RoadKind)");
  visit("road_amp", &O::road_amp, S::kNy, "road amplitude per flexible coordinate (ny) [m]");
  visit("road_t0", &O::road_t0, S::kScalar, "road step time / sine start [s]");
  visit("road_freq", &O::road_freq, S::kScalar, "road sine frequency [Hz]");
  visit("x0", &O::x0, S::kNqNv, "initial [q, v] (nq + nv)");
  visit("dt", &O::dt, S::kScalar, "time step [s], finite and > 0");
  visit("nsteps", &O::nsteps, S::kScalar, "steps of the run, >= 0");
  visit("record_every", &O::record_every, S::kScalar, "sampling period [steps], >= 1");
  visit("integrator", &O::integrator, S::kScalar, "integration scheme (Integrator)");
  visit("plant", &O::plant, S::kScalar, "plant variant (PlantVariant)");
  visit("control", &O::control, S::kScalar, "how the torque is formed (ControlMode)");
  visit("hold_every", &O::hold_every, S::kScalar, "zero-order-hold period [steps], >= 1");
  visit("u_fixed", &O::u_fixed, S::kNslow, "torque of ControlMode.FIXED (nslow)");
  visit("state_bound", &O::state_bound, S::kScalar, "divergence bound on |x_i|, > 0");
  visit("nominal", &O::nominal, S::kScalar,
        "use the fused nominal closed loop (controller model = plant, SMIC on every row)");
  visit("specialise", &O::specialise, S::kScalar,
        "use a build-time specialisation of the closed loop whose assumptions hold for pc "
        "(e.g. diagonal gains; the same trajectory bit for bit); false: the general variant");
  visit("min_dls_ratio", &O::min_dls_ratio, S::kScalar,
        "stop (Status.ILL_CONDITIONED) when s^2/(s^2 + k_m) of jac.sigma_min falls below; "
        "in [0, 1), 0: off");
  visit("limits", &O::limits, S::kScalar, "position/velocity limit check (LimitMode)");
  visit("limit_lower", &O::limit_lower, S::kAny,
        "lower bounds of [q, v] (nq + nv; -inf: none), needed unless limits is OFF");
  visit("limit_upper", &O::limit_upper, S::kAny,
        "upper bounds of [q, v] (nq + nv; +inf: none), needed unless limits is OFF");
}

/// Check `opts` against `model`: every vector's size, every scalar's range, every blend.
/// @throws std::invalid_argument naming the field, the value and what is allowed.
void validate(const Model& model, const RunOptions& opts);

/// Serialise as text, one record per field: `name count v1 ... vcount` (enums and bools as
/// their integer values, blends as 5 numbers each, doubles with 17 significant digits: exact).
std::string to_text(const RunOptions& opts);

/// Parse `to_text` output (unknown or malformed records throw std::invalid_argument naming
/// the record; fields without a record keep their defaults).  `where` prefixes the messages.
RunOptions from_text(const std::string& text, const std::string& where = "RunOptions");

}  // namespace smic
