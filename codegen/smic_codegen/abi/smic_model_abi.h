/* smic model ABI: what a compiled model (built in, or a user model compiled at run time into a
 * shared library) hands to the core.  One C header, the single definition of the layout: the C++
 * core includes it, and the code generator copies it next to every generated model.
 *
 * A model library exports `smic_model_entry_v<SMIC_MODEL_ABI_VERSION>` (runtime models) or
 * `smic_<name>_model_entry` (built-ins, linked statically); both return a pointer to a constant
 * smic_model_entry whose first fields repeat the ABI version and the struct sizes, checked at
 * load time (cpp/src/registry.cpp also checks every closed-loop function's inputs and outputs).
 * Increment SMIC_MODEL_ABI_VERSION on any change of these structs or of the calling convention of
 * the generated functions (casadi_int = int, casadi_real = double, dense column-major outputs).
 *
 * History: v1 (smic 0.1) had no sizes and no offsets; v2 adds struct_size,
 * function_entry_size, generator_version and the offsets aux_u ... pc_k_m.
 */
#ifndef SMIC_MODEL_ABI_H
#define SMIC_MODEL_ABI_H

#define SMIC_MODEL_ABI_VERSION 2
/* the exported entry point of a runtime model library (keep the suffix = the version above) */
#define SMIC_MODEL_ENTRY_FN smic_model_entry_v2
#define SMIC_MODEL_ENTRY_SYMBOL "smic_model_entry_v2"
/* prefix of the entry point of every ABI version (a loader names an older library's version) */
#define SMIC_MODEL_ENTRY_PREFIX "smic_model_entry_v"

#ifdef __cplusplus
extern "C" {
#endif

/* A CasADi-generated evaluation function and its work-size query. */
typedef int (*smic_casadi_eval)(const double** arg, double** res, int* iw, double* w, int mem);
typedef int (*smic_casadi_work)(int* sz_arg, int* sz_res, int* sz_iw, int* sz_w);

typedef struct smic_function_entry {
  const char* name;      /* short name, e.g. "cl_rhs" (symbol smic_<model>_<name>) */
  smic_casadi_eval eval; /* evaluation entry point */
  smic_casadi_work work; /* work-size query */
  int n_in;              /* number of inputs */
  int n_out;             /* number of outputs */
  const int* in_sizes;   /* dense size of each input (n_in) */
  const int* out_rows;   /* rows of each output (n_out); outputs are dense, column-major */
  const int* out_cols;   /* columns of each output (n_out) */
} smic_function_entry;

typedef struct smic_model_entry {
  int abi_version;                       /* SMIC_MODEL_ABI_VERSION of the generator */
  int struct_size;                       /* sizeof(smic_model_entry) of the generator */
  int function_entry_size;               /* sizeof(smic_function_entry) of the generator */
  const char* generator_version;         /* smic_codegen version that wrote the entry */
  const char* name;                      /* registry name */
  const smic_function_entry* functions;  /* function table */
  int n_functions;                       /* length of the table */
  const char* manifest;                  /* the model's manifest (JSON text, UTF-8) */
  int nq, nv, ny, m, dim_ee;             /* coordinates, velocities, flexible coords, task rows, ee axes */
  int velocity_is_qdot;                  /* 1 if q' = v (holonomic), 0 for quasi-velocities */
  /* offsets the core needs, computed by the generator from the channel list and the pc
   * layout (-1 where the model has none) */
  int aux_u;                             /* aux index of the first applied torque u (nslow) */
  int aux_contact;                       /* aux index of the contact force f.contact */
  int aux_sigma_min;                     /* aux index of jac.sigma_min */
  int pc_k_m;                            /* offset of k_m in pc */
} smic_model_entry;

#ifdef __cplusplus
}
#endif

#endif /* SMIC_MODEL_ABI_H */
