# Build-time code generation: python -m smic_codegen --out <build>/generated.
# The generated C never enters the source tree.
set(SMIC_GEN_DIR "${CMAKE_CURRENT_BINARY_DIR}/generated" CACHE INTERNAL "generated code dir")
# keep the caller's PYTHONPATH: pip's isolated build environment (casadi) is on it
set(_pypath "${CMAKE_CURRENT_SOURCE_DIR}")
if(DEFINED ENV{PYTHONPATH} AND NOT "$ENV{PYTHONPATH}" STREQUAL "")
  set(_pypath "${CMAKE_CURRENT_SOURCE_DIR}:$ENV{PYTHONPATH}")
endif()
execute_process(
  COMMAND "${CMAKE_COMMAND}" -E env "PYTHONPATH=${_pypath}"
          "${Python_EXECUTABLE}" -m smic_codegen --list
  OUTPUT_VARIABLE _models OUTPUT_STRIP_TRAILING_WHITESPACE
  RESULT_VARIABLE _rc ERROR_VARIABLE _err)
if(NOT _rc EQUAL 0)
  message(FATAL_ERROR "smic_codegen --list failed (is casadi installed for ${Python_EXECUTABLE}?)\n${_err}")
endif()
string(REPLACE "\n" ";" SMIC_MODELS "${_models}")
set(SMIC_MODELS "${SMIC_MODELS}" CACHE INTERNAL "registered models")
message(STATUS "smic: models ${SMIC_MODELS}")

# The lane forms of the closed-loop functions (codegen/smic_codegen/lanes.py; smic.sweep(lanes=...)):
# off by default, they multiply the generated C of the built-ins (every width of every cl_rhs*) and the
# package build time.  pip install . -Ccmake.define.SMIC_LANES=ON (bench/README.md).
option(SMIC_LANES "Generate and compile the built-ins' lane forms (sweeps, bench)" OFF)
# the widths (comma-separated; the sanitizer test build takes 2 alone: the baseline body)
set(SMIC_LANE_WIDTHS "2,4,8" CACHE STRING "Lane widths of the built-ins' lane forms (SMIC_LANES)")
set(_lanes_arg "")
if(SMIC_LANES)
  set(_lanes_arg "--lanes" "--lane-widths" "${SMIC_LANE_WIDTHS}")
endif()
message(STATUS "smic: lane forms of the built-ins ${SMIC_LANES} (widths ${SMIC_LANE_WIDTHS})")

file(GLOB_RECURSE _codegen_py CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/smic_codegen/*.py")
set(_hot "")
set(_terms "")
set(_entries "")
set(_lanes "")
set(_outputs "${SMIC_GEN_DIR}/registry_table.inc")
foreach(m IN LISTS SMIC_MODELS)
  list(APPEND _hot "${SMIC_GEN_DIR}/${m}/smic_${m}_hot.c" "${SMIC_GEN_DIR}/${m}/smic_${m}_hot2.c")
  list(APPEND _terms "${SMIC_GEN_DIR}/${m}/smic_${m}_terms.c")
  list(APPEND _entries "${SMIC_GEN_DIR}/${m}/smic_${m}_entry.c")
  if(SMIC_LANES)
    foreach(half IN ITEMS a b)  # emit.lanes_stems
      list(APPEND _lanes "${SMIC_GEN_DIR}/${m}/smic_${m}_${half}_lanes.c")
      list(APPEND _outputs "${SMIC_GEN_DIR}/${m}/smic_${m}_${half}_lanes.c"
           "${SMIC_GEN_DIR}/${m}/smic_${m}_${half}_lanes.h")
    endforeach()
  endif()
  list(APPEND _outputs "${SMIC_GEN_DIR}/${m}/smic_${m}_hot.c" "${SMIC_GEN_DIR}/${m}/smic_${m}_hot2.c"
       "${SMIC_GEN_DIR}/${m}/smic_${m}_terms.c" "${SMIC_GEN_DIR}/${m}/smic_${m}_hot2.h"
       "${SMIC_GEN_DIR}/${m}/smic_${m}_entry.c"
       "${SMIC_GEN_DIR}/${m}/smic_${m}_hot.h" "${SMIC_GEN_DIR}/${m}/smic_${m}_terms.h"
       "${SMIC_GEN_DIR}/${m}/manifest.json")
endforeach()
add_custom_command(
  OUTPUT ${_outputs}
  COMMAND "${CMAKE_COMMAND}" -E env "PYTHONPATH=${_pypath}"
          "${Python_EXECUTABLE}" -m smic_codegen --out "${SMIC_GEN_DIR}" ${_lanes_arg}
  DEPENDS ${_codegen_py}
  COMMENT "smic: generating model code with CasADi"
  VERBATIM)
add_custom_target(smic_codegen DEPENDS ${_outputs})

# Generated C: one static library at -O2 -fno-math-errno.  -O3 buys nothing for the long
# straight-line CasADi code (callgrind: the same instruction count for model 1, bench/README.md)
# and compiles slower; -fno-math-errno lets GCC inline sqrt and merge sin/cos of one angle into
# sincos.  It does not touch NaN/Inf semantics (unlike -ffast-math), so divergence detection is
# unaffected.
# The same flags as smic.compile_model uses for user models (python/smic/compile.py: C_FLAGS), so
# a built-in re-described as a user model runs bitwise identically.
add_library(smic_generated STATIC ${_hot} ${_terms} ${_entries} ${_lanes})
add_dependencies(smic_generated smic_codegen)
set_source_files_properties(${_hot} ${_terms} ${_entries} PROPERTIES COMPILE_OPTIONS "-O2;-fno-math-errno")
# the lane forms (codegen/smic_codegen/lanes.py): the same flags, and no a*b+c contraction in
# their AVX-512 / AVX2 bodies, so they perform exactly the scalar code's operations
if(SMIC_LANES)
  set_source_files_properties(${_lanes} PROPERTIES COMPILE_OPTIONS "-O2;-fno-math-errno;-ffp-contract=off;-Wno-psabi")
endif()
# each model directory holds its headers; the ABI header is shared with the core
set(_gen_dirs "")
foreach(m IN LISTS SMIC_MODELS)
  list(APPEND _gen_dirs "${SMIC_GEN_DIR}/${m}")
endforeach()
target_include_directories(smic_generated PUBLIC "${SMIC_GEN_DIR}" ${_gen_dirs}
                           "${CMAKE_CURRENT_SOURCE_DIR}/smic_codegen/abi")
target_compile_options(smic_generated PRIVATE -w)  # CasADi's output is not ours to lint
