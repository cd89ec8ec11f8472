// smic: the lane stepper — W runs advanced in lockstep, each right-hand-side stage ONE call of
// the generated lane form (codegen/smic_codegen/lanes.py) that evaluates all W runs at once.
//
// The lane forms are the model's closed-loop functions (Model::f_rhs, f_rhs_aux) under the name
// "<name>.lanes<W>": the stage functions are required for a width, the *_aux forms (the
// sampling) are used when present.  The state, the stage states and the stage derivatives
// live lane-interleaved ([k * W + l], structure of arrays) in the stepper, and the RK stage
// combinations are `step`'s expressions element by element (the same operations in the same
// order, vectorised across lanes); so are the reference's base x0 + v0 t and end_step's state
// check.  Per lane remain the reference blends and the road (add_blends / eval_road, for the
// runs that have them), the zero-order hold (begin_step), the limits check and a failing
// state (end_step) and the sample checks (take_sample).  The lane form performs the scalar
// function's operations in the same order, so a lane run equals the scalar run bit for bit
// (tests/test_lanes.py).
#pragma once

#include <cstddef>
#include <utility>
#include <vector>

#include "smic/data.hpp"
#include "smic/model.hpp"

namespace smic {

/// Widths of the lane forms a model's table carries (the generator's `lanes.WIDTHS`) that
/// this CPU runs: each width is compiled for its instruction set (8: AVX-512F, 4: AVX2).
std::vector<int> lane_widths(const Model& model);

/// The widest lane width this CPU runs: 8 with AVX-512F, 4 with AVX2, else 2.
int native_lane_width();

/// What lanes "auto" means for `model`: its widest lane form the CPU runs natively, else 1
/// (no lane forms: the model was built without them).
int auto_lane_width(const Model& model);

/// Index of the plant variant `rhs` calls for `d` (0 flexible, 1 rigid, 2 nominal).
int rhs_variant(const Data& d);

/// The element-wise loops of a lane step at one width, each compiled for that width's
/// instruction set (cpp/src/lanes.cpp); `n`: state components, `N` = n W, masks 1.0 / 0.0.
struct LaneKernels {
  void (*axpy)(std::size_t N, double* out, const double* a, const double* c, const double* b);
  void (*rk4)(std::size_t N, double* out, const double* x, const double* h6, const double* k1,
              const double* k2, const double* k3, const double* k4);
  void (*heun)(std::size_t N, double* out, const double* x, const double* hh, const double* k1,
               const double* k2);
  void (*reference)(int m, const double* x0, const double* v0, const double* t, double* ref);
  void (*commit)(int n, const double* on, const double* bound, const double* xn, double* x,
                 double* bad);
};

class LaneStepper {
 public:
  /// @throws std::invalid_argument if `model` has no lane form of `width`.
  LaneStepper(const Model& model, int width);
  int width() const { return width_; }

  /// Start lane `l` on the run configured (and reset) in `d`: its constants (p, pm, pc, pe,
  /// F_d, the reference's x0 and v0, the steps), its state and its hold.
  void load(int l, const Data& d);

  /// One step of every lane l with active[l] != 0; all of them share `d[l]->integrator` and
  /// `rhs_variant(*d[l])` (the caller groups runs so).  Afterwards each lane's status, nstep
  /// and t are as after `step`.  The state of a *resident* lane (no zero-order hold, no
  /// limits check, RK4 or Heun: it needs nothing of its Data between samples but the clock)
  /// stays in the stepper: d[l]->x is written when the step fails, by `eval_aux` for the
  /// sampled lanes and by `store`; other lanes' Data hold their state after every step.  An
  /// idle lane keeps its state.  No heap allocation.
  void step(Data* const* d, const unsigned char* active);

  /// Write lane l's current state into d.x (a no-op unless the lane is resident).
  void store(int l, Data& d) const;

  /// The aux channels of every lane l with want[l] != 0 at its current (t, x) into d[l]->aux
  /// (one lane call; the scalar *_aux per lane if the model has no lane form of it).  Returns
  /// false for the lanes' evaluation error (then every wanted lane failed).
  bool eval_aux(Data* const* d, const unsigned char* want);

 private:
  // one stage at lane times t (new_time: evaluate the references and the road at t) from the
  // interleaved state xin into the interleaved derivative kout
  bool stage(Data* const* d, const unsigned char* active, bool new_time, const double* xin,
             double* kout);
  // the per-lane inputs of a stage at t_[l]: references, road
  void stage_inputs(Data* const* d, const unsigned char* active);

  const Model& model_;
  int width_;
  const LaneKernels* kern_;  // the loops at width_
  int fn_[3] = {-1, -1, -1};      // lane forms of f_rhs[v]
  int fn_aux_[3] = {-1, -1, -1};  // lane forms of f_rhs_aux[v] (-1: scalar sampling)
  // lane forms of the build-time specialisations: {scalar stage function, its lane form}
  std::vector<std::pair<int, int>> fn_special_;
  std::vector<double> in_[8];     // lane-interleaved inputs [k * W + l]
  std::vector<double> x_, xs_, k_[4];  // interleaved state, stage state, stage derivatives
  std::vector<double> hv_[3];     // interleaved 0.5 h, h, h / 6 of each lane's step
  std::vector<double> aux_;       // interleaved aux channels
  std::vector<double> t_, h_;     // per-lane stage times and steps
  std::vector<double> t0_;         // per lane: the time at the start of the step
  std::vector<double> ref_x0_, ref_v0_;  // interleaved reference offsets and velocities (m)
  std::vector<double> bound_;      // per lane: the state check's bound (checked_bound)
  std::vector<double> blend_t0_;   // per lane: its run's earliest blend start (+inf: none)
  std::vector<double> on_, bad_;   // per lane masks of a step (1.0 / 0.0)
  std::vector<unsigned char> ok_;
  // per lane (load): the run has a road input / its state stays here
  std::vector<unsigned char> road_, resident_;
  int variant_ = 0;
  int stage_fn_ = -1;  // the lane form this step calls: fn_[variant_] or a specialisation's
};

}  // namespace smic
