/* smic model ABI: what a compiled model (built in, or a user model compiled at run time into a
 * shared library) hands to the core.  One C header, the single definition of the layout: the C++
 * core includes it, and the code generator copies it next to every generated model.
 *
 * A model library exports `smic_model_entry_v<SMIC_MODEL_ABI_VERSION>` (runtime models) or
 * `smic_<name>_model_entry` (built-ins, linked statically); both return a pointer to a constant
 * smic_model_entry whose first field repeats the ABI version, checked at load time.
 * Increment SMIC_MODEL_ABI_VERSION on any change of these structs or of the calling convention of
 * the generated functions (casadi_int = int, casadi_real = double, dense column-major outputs).
 */
#ifndef SMIC_MODEL_ABI_H
#define SMIC_MODEL_ABI_H

#define SMIC_MODEL_ABI_VERSION 1
/* the exported entry point of a runtime model library (keep the suffix = the version above) */
#define SMIC_MODEL_ENTRY_FN smic_model_entry_v1
#define SMIC_MODEL_ENTRY_SYMBOL "smic_model_entry_v1"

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
  const char* name;                      /* registry name */
  const smic_function_entry* functions;  /* function table */
  int n_functions;                       /* length of the table */
  const char* manifest;                  /* the model's manifest (JSON text, UTF-8) */
  int nq, nv, ny, m, dim_ee;             /* coordinates, velocities, flexible coords, task rows, ee axes */
  int velocity_is_qdot;                  /* 1 if q' = v (holonomic), 0 for quasi-velocities */
} smic_model_entry;

#ifdef __cplusplus
}
#endif

#endif /* SMIC_MODEL_ABI_H */
