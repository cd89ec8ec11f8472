// smic: the lane stepper — W runs advanced in lockstep, each right-hand-side stage ONE call of
// the generated lane form (codegen/smic_codegen/lanes.py) that evaluates all W runs at once.
//
// Everything else of a step is the scalar code of step.cpp, per lane: the references and the
// road (eval_reference / eval_road), the zero-order hold (begin_step), the RK stage states and
// the update (the same Eigen expressions as `step`), the state check (end_step) and the
// sampling (sample_state).  The lane form performs the scalar function's operations in the
// same order, so a lane run equals the scalar run bit for bit (tests/test_lanes.py).
#pragma once

#include <vector>

#include "smic/data.hpp"
#include "smic/model.hpp"

namespace smic {

/// Widths of the lane forms a model's table carries (the generator's `lanes.WIDTHS`).
std::vector<int> lane_widths(const Model& model);

/// The lane width "auto" resolves to on this CPU: 8 with AVX-512F, 4 with AVX2, else 2
/// (the generated lane objects carry one body per instruction set, chosen at load time).
int native_lane_width();

/// What lanes "auto" means for `model`: its widest lane form the CPU runs natively, else 1
/// (no lane forms: the model was built without them).
int auto_lane_width(const Model& model);

/// Index of the plant variant `rhs` calls for `d` (0 flexible, 1 rigid, 2 nominal).
int rhs_variant(const Data& d);

class LaneStepper {
 public:
  /// @throws std::invalid_argument if `model` has no lane form of `width`.
  LaneStepper(const Model& model, int width);
  int width() const { return width_; }

  /// Copy the run constants of lane `l` (p, pm, pc, pe) from its configured Data.
  void load(int l, const Data& d);

  /// One step of every lane l with active[l] != 0; all of them share `d[l]->integrator` and
  /// `rhs_variant(*d[l])` (the caller groups runs so).  Afterwards each lane's status says
  /// whether its step failed (as after `step`).  No heap allocation.
  void step(Data* const* d, const unsigned char* active);

 private:
  using Buf = std::vector<double> Data::*;
  // one stage: lane l evaluates the closed loop at (t[l], (d[l]->*x)) into d[l]->*k
  bool stage(Data* const* d, const unsigned char* active, const double* t, Buf x, Buf k);

  const Model& model_;
  int width_;
  int fn_[3] = {-1, -1, -1};  // lane forms of cl_rhs, cl_rhs_rigid, cl_rhs_nominal
  std::vector<double> in_[8];  // lane-interleaved inputs [k * W + l]
  std::vector<double> out_;    // lane-interleaved xdot
  std::vector<double> t_;      // per-lane stage times
  std::vector<unsigned char> ok_;
  int variant_ = 0;
};

}  // namespace smic
