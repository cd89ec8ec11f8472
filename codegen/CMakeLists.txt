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

# Instruction-set tiers of the stage units (smic_codegen/sources.py "Instruction-set tiers"): a
# twin of every stage unit per tier, the core calls the best one the CPU has (same bits: no FMA
# contraction).  Default: x86-64-v3 and -v4 where the compiler knows them (GCC >= 11, Clang >= 12)
# on x86-64; none elsewhere.  -DSMIC_ISA_TIERS="" builds the baseline alone.
include(CheckCCompilerFlag)
set(_tiers_default "")
if(CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|AMD64|amd64)$")
  check_c_compiler_flag("-march=x86-64-v4" SMIC_HAVE_MARCH_V4)
  if(SMIC_HAVE_MARCH_V4)
    set(_tiers_default "x86-64-v3,x86-64-v4")
  endif()
endif()
set(SMIC_ISA_TIERS "${_tiers_default}" CACHE STRING
    "Instruction-set tiers of the built-ins' stage units (comma-separated; empty: baseline only)")
set(_tiers_arg "--isa-tiers=${SMIC_ISA_TIERS}")
message(STATUS "smic: stage-unit ISA tiers '${SMIC_ISA_TIERS}'")

file(GLOB_RECURSE _codegen_py CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/smic_codegen/*.py")
# The C files and their flags come from the generator (smic_codegen/sources.py UNIT_FLAGS, no
# CasADi): the stage functions at -O3 -fno-math-errno, the rest at -Og -fno-math-errno, the same
# flags as smic.compile_model uses for user models, so a built-in re-described as a user model
# runs bitwise identically.  -fno-math-errno lets GCC inline sqrt; it does not touch NaN/Inf
# semantics (unlike -ffast-math), so divergence detection is unaffected.
execute_process(
  COMMAND "${CMAKE_COMMAND}" -E env "PYTHONPATH=${_pypath}"
          "${Python_EXECUTABLE}" -m smic_codegen --out "${SMIC_GEN_DIR}" --list-sources ${_lanes_arg}
          ${_tiers_arg}
  OUTPUT_VARIABLE _source_lines OUTPUT_STRIP_TRAILING_WHITESPACE
  RESULT_VARIABLE _rc ERROR_VARIABLE _err)
if(NOT _rc EQUAL 0)
  message(FATAL_ERROR "smic_codegen --list-sources failed\n${_err}")
endif()
string(REPLACE "\n" ";" _source_lines "${_source_lines}")
set(_sources "")
set(_outputs "${SMIC_GEN_DIR}/registry_table.inc")
foreach(line IN LISTS _source_lines)
  string(REGEX MATCH "^[^|]*" _src "${line}")
  string(REGEX REPLACE "^[^|]*[|]" "" _flags "${line}")
  separate_arguments(_flags UNIX_COMMAND "${_flags}")
  string(REGEX REPLACE "\\.c$" ".h" _hdr "${_src}")
  list(APPEND _sources "${_src}")
  list(APPEND _outputs "${_src}")
  if(NOT _src MATCHES "_entry\\.c$")
    list(APPEND _outputs "${_hdr}")
  endif()
  if(_src MATCHES "_lanes\\.c$")
    # the lane forms (codegen/smic_codegen/lanes.py): no a*b+c contraction in their AVX-512 /
    # AVX2 bodies, so they perform exactly the scalar code's operations; no note on the vector
    # argument ABI (their vector functions are always inlined)
    list(APPEND _flags "-ffp-contract=off" "-Wno-psabi")
  endif()
  set_source_files_properties("${_src}" PROPERTIES COMPILE_OPTIONS "${_flags}")
endforeach()
foreach(m IN LISTS SMIC_MODELS)
  list(APPEND _outputs "${SMIC_GEN_DIR}/${m}/manifest.json")
endforeach()
add_custom_command(
  OUTPUT ${_outputs}
  COMMAND "${CMAKE_COMMAND}" -E env "PYTHONPATH=${_pypath}"
          "${Python_EXECUTABLE}" -m smic_codegen --out "${SMIC_GEN_DIR}" ${_lanes_arg} ${_tiers_arg}
  DEPENDS ${_codegen_py}
  COMMENT "smic: generating model code with CasADi"
  VERBATIM)
add_custom_target(smic_codegen DEPENDS ${_outputs})

add_library(smic_generated STATIC ${_sources})
add_dependencies(smic_generated smic_codegen)
# each model directory holds its headers; the ABI header is shared with the core
set(_gen_dirs "")
foreach(m IN LISTS SMIC_MODELS)
  list(APPEND _gen_dirs "${SMIC_GEN_DIR}/${m}")
endforeach()
target_include_directories(smic_generated PUBLIC "${SMIC_GEN_DIR}" ${_gen_dirs}
                           "${CMAKE_CURRENT_SOURCE_DIR}/smic_codegen/abi")
target_compile_options(smic_generated PRIVATE -w)  # CasADi's output is not ours to lint
