// smic: constant model description (dims, generated function table, names, defaults).
#pragma once

#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "smic_model_abi.h"

namespace smic {

// The model ABI (function table + manifest) is one C header shared with the generated code.
using CasadiEval = smic_casadi_eval;  ///< CasADi evaluation function (casadi_int = int)
using CasadiWork = smic_casadi_work;  ///< CasADi work-size query
using FunctionEntry = smic_function_entry;  ///< one generated function of a model's table
using ModelEntry = smic_model_entry;        ///< what a compiled model hands to the core

/// Which plant the closed loop integrates.
enum class PlantVariant : int {
  kFlexible = 0,  ///< full model (1') with the base spring
  kRigid = 1,     ///< slow model (8): y locked to the road input
};

/// The closed-loop stage functions, indexed by stage_variant(): each a variant of
/// codegen/smic_codegen/closed_loop.py; a user model's library may lack some (variant groups
/// compiled on first use, smic.compile): their indices in Model::f_rhs are then -1.
inline constexpr const char* kStageFunctions[3] = {"cl_rhs", "cl_rhs_rigid", "cl_rhs_nominal"};

/// Index into Model::f_rhs / f_rhs_aux of the closed loop a run with this plant calls.
inline int stage_variant(PlantVariant plant, bool nominal) {
  return plant == PlantVariant::kRigid ? 1 : (nominal ? 2 : 0);
}

/// A stage function specialised at build time (codegen/smic_codegen/variants.py): it computes
/// its parent's xdot bit for bit when its predicate holds for the run's pc.
struct Specialisation {
  int parent = -1;   // the variant it specialises: index into Model::f_rhs
  int f_stage = -1;  // <parent>_<tag>: the specialised stage function
  int f_holds = -1;  // <parent>_<tag>_holds(pc) -> 1 when its assumptions hold
};

/// Immutable model: dimensions, function table and manifest.  Shared by all runs and threads.
struct Model {
  std::string name;       // registry name
  std::string manifest;   // JSON manifest (names, units, defaults, layouts)
  std::string library;    // shared library it was loaded from (empty: built in)
  int nq = 0;             // generalized coordinates
  int nv = 0;             // velocity coordinates of the state (nq unless quasi-velocities)
  bool velocity_is_qdot = true;  // q' = v
  int ny = 0;             // flexible (fast) coordinates
  int nslow = 0;          // slow coordinates = actuated inputs nu
  int m = 0;              // task dimension
  int nx = 0;             // closed-loop state size nq + nv + 2 m: [q, v, Z_c, I_s]
  int naux = 0;           // recorded auxiliary channels
  int np = 0;             // plant parameter vector size
  int npc = 0;            // controller parameter vector size
  int npe = 0;            // environment parameter vector size
  int dim_ee = 0;         // end-effector position axes
  // offsets written by the generator into the model's entry (ABI v2); -1 where absent
  int aux_u = -1;          // aux index of the applied torque u (nslow channels)
  int aux_contact = -1;    // aux index of the contact force f.contact
  int aux_sigma_min = -1;  // aux index of jac.sigma_min (the DLS check)
  int pc_k_m = -1;         // offset of k_m in pc (the DLS check)
  const FunctionEntry* functions = nullptr;  // table of generated functions
  int n_functions = 0;
  // the copy of the library's table `functions` points to when the stage functions call an
  // instruction-set tier (registry.cpp; shared: copies of a Model keep the pointer valid)
  std::shared_ptr<const std::vector<FunctionEntry>> tier_table;
  // the instruction-set tier the stage functions run ("baseline", "x86-64-v3", "x86-64-v4":
  // smic_codegen/sources.py ISA_TIERS)
  std::string isa = "baseline";
  // indices of the hot-path functions in `functions`
  // -1: not in this library (validate() refuses a run that needs it, naming the function)
  int f_rhs[3] = {-1, -1, -1};      // kStageFunctions: cl_rhs, cl_rhs_rigid, cl_rhs_nominal
  int f_rhs_aux[3] = {-1, -1, -1};  // the same with the recorded channels (*_aux)
  // every *_holds of the function table, in table order (= preference within a parent)
  std::vector<Specialisation> specialisations;
  int f_init = -1;              // cl_init
  int f_qdot = -1;              // qdot: q' = S(q) v (nonholonomic semi-implicit Euler)
  // largest work sizes over all functions (Data allocates these once)
  int sz_arg = 0, sz_res = 0, sz_iw = 0, sz_w = 0;

  /// Index of the function called `fname`, or -1.
  int find(const std::string& fname) const;
  /// Number of channels recorded per sample: state then aux.
  int nchan() const { return nx + naux; }
};

/// The highest instruction-set tier of the stage functions this process may call: the CPU's
/// ("baseline", "x86-64-v3" or "x86-64-v4"), capped by the environment variable SMIC_ISA.
/// @throws std::invalid_argument if SMIC_ISA names no tier (the message lists them).
std::string isa_tier();

/// Names of the registered models, in registration order.
std::vector<std::string> list_models();

/// The registered model `name` (built once, then shared).
/// @throws std::invalid_argument if no model has that name (the message lists the valid ones).
const Model& get_model(const std::string& name);

/// True if `name` is a model linked into the core.
bool is_builtin_model(const std::string& name);

/// Load a model library written by smic.compile_model and register its model.
///
/// Loading the same content again returns the model already registered; a library with the
/// name of a registered runtime model but other content becomes what get_model(name) returns
/// (models handed out before keep working: libraries are never unloaded).
/// The library is closed again on every failure.
/// `expected_name` / `expected_key` (if not empty): the model name and the cache key
/// (`smic_build_key`, written by smic.compile) the library must carry; checked before it is
/// registered, so a library of another model or build never stands in for the requested one.
/// @throws std::runtime_error if the library cannot be loaded, was built for another model
///         ABI, or its entry or function table does not match what the core expects (struct
///         size, function inputs / outputs and their sizes, offsets);
///         LibraryMismatch if it is not the expected model or build;
///         std::invalid_argument if it is named like a built-in model.
const Model& load_model_library(const std::string& path, const std::string& expected_name = "",
                                const std::string& expected_key = "");

/// A model library that is not the model or build it was loaded as (a stale or swapped file).
struct LibraryMismatch : std::runtime_error {
  using std::runtime_error::runtime_error;
};

/// The symbol holding a runtime library's cache key (a NUL-terminated hex string).
inline constexpr const char* kBuildKeySymbol = "smic_build_key";

}  // namespace smic
