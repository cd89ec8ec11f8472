# smic C++ microbenchmarks (issue 6).
#
# Two ways to build:
#   * inside the main project:   -DSMIC_BUILD_BENCH=ON (the top-level CMakeLists adds this dir)
#   * standalone (no pybind11):  cmake -S bench/cpp -B BUILD -DCMAKE_BUILD_TYPE=Release
#                                cmake --build BUILD -j2
#     builds the code generator's output and the core from the source tree with the
#     same flags as the package (needs Python with casadi, Eigen 3.3+ from the cmeel-eigen wheel
#     or the system, a C++17 compiler).
#
# Targets: smic_bench_builtin (always; built-in harness), smic_bench_gbench (when Google
# Benchmark is found, e.g. Debian's libbenchmark-dev) and smic_profile (a bare step loop for
# callgrind).  SMIC_BENCH_MUJOCO=ON (default AUTO:
# when `import mujoco` works) adds MuJoCo's mj_step on bench/mjcf/model1_passive.xml.
cmake_minimum_required(VERSION 3.20)

if(NOT TARGET smic_core)
  project(smic_bench LANGUAGES C CXX)
  get_filename_component(SMIC_ROOT "${CMAKE_CURRENT_SOURCE_DIR}/../.." ABSOLUTE)
  option(SMIC_NATIVE "Compile with -march=native (not portable)" OFF)
  if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
    set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
  endif()
  set(CMAKE_CXX_STANDARD 17)
  set(CMAKE_CXX_STANDARD_REQUIRED ON)
  if(SMIC_NATIVE)
    add_compile_options(-march=native)
  endif()
  find_package(Python REQUIRED COMPONENTS Interpreter)
  # Eigen as in the top-level CMakeLists: the cmeel-eigen wheel or the system package
  execute_process(
    COMMAND "${Python_EXECUTABLE}" -c
            "import sys, os; print(';'.join(os.path.join(p, 'cmeel.prefix') for p in sys.path if os.path.isdir(os.path.join(p, 'cmeel.prefix'))))"
    OUTPUT_VARIABLE _cmeel OUTPUT_STRIP_TRAILING_WHITESPACE)
  list(APPEND CMAKE_PREFIX_PATH ${_cmeel})
  find_package(Eigen3 3.3 CONFIG REQUIRED)
  # a private copy of the code generator can be built instead (profiling prototypes)
  set(SMIC_CODEGEN_DIR "${SMIC_ROOT}/codegen" CACHE PATH "code generator to build")
  add_subdirectory("${SMIC_CODEGEN_DIR}" codegen)
  # the core without the Python module: every source of cpp/src
  file(GLOB _core_src CONFIGURE_DEPENDS "${SMIC_ROOT}/cpp/src/*.cpp")
  find_package(Threads REQUIRED)
  add_library(smic_core STATIC ${_core_src})
  target_include_directories(smic_core PUBLIC "${SMIC_ROOT}/cpp/include")
  target_link_libraries(smic_core PUBLIC smic_generated Eigen3::Eigen Threads::Threads)
  add_dependencies(smic_core smic_codegen)
else()
  get_filename_component(SMIC_ROOT "${CMAKE_CURRENT_SOURCE_DIR}/../.." ABSOLUTE)
endif()

string(TOUPPER "${CMAKE_BUILD_TYPE}" _bt)
set(_defs
    SMIC_BENCH_BUILD_TYPE="${CMAKE_BUILD_TYPE}"
    SMIC_BENCH_C_FLAGS="${CMAKE_C_FLAGS} ${CMAKE_C_FLAGS_${_bt}}"
    SMIC_BENCH_CXX_FLAGS="${CMAKE_CXX_FLAGS} ${CMAKE_CXX_FLAGS_${_bt}}"
    SMIC_BENCH_COMPILER="${CMAKE_CXX_COMPILER_ID} ${CMAKE_CXX_COMPILER_VERSION}")
if(SMIC_NATIVE)
  list(APPEND _defs SMIC_BENCH_NATIVE=1)
endif()
# the generated C has its own per-source options (codegen/CMakeLists.txt): report them too
if(NOT SMIC_CODEGEN_DIR)
  set(SMIC_CODEGEN_DIR "${SMIC_ROOT}/codegen")
endif()
list(GET SMIC_MODELS 0 _m0)
get_source_file_property(_gen_opts "${SMIC_GEN_DIR}/${_m0}/smic_${_m0}_cl_nominal.c"
                         DIRECTORY "${SMIC_CODEGEN_DIR}" COMPILE_OPTIONS)
if(NOT _gen_opts)
  set(_gen_opts "")
endif()
string(REPLACE ";" " " _gen_opts "${_gen_opts}")
list(APPEND _defs SMIC_BENCH_GEN_FLAGS="${CMAKE_C_FLAGS} ${CMAKE_C_FLAGS_${_bt}} ${_gen_opts}")

# MuJoCo (optional peer): headers and libmujoco.so from the Python wheel
set(SMIC_BENCH_MUJOCO AUTO CACHE STRING "Benchmark MuJoCo's mj_step too (ON, OFF, AUTO)")
set(_mj_ok OFF)
if(NOT SMIC_BENCH_MUJOCO STREQUAL "OFF")
  if(NOT Python_EXECUTABLE)
    find_package(Python COMPONENTS Interpreter)
  endif()
  execute_process(
    COMMAND "${Python_EXECUTABLE}" -c
            "import mujoco, os, glob; d = os.path.dirname(mujoco.__file__); print(d + ';' + sorted(glob.glob(os.path.join(d, 'libmujoco.so*')))[0])"
    OUTPUT_VARIABLE _mj OUTPUT_STRIP_TRAILING_WHITESPACE RESULT_VARIABLE _mj_rc ERROR_QUIET)
  if(_mj_rc EQUAL 0 AND _mj)
    list(GET _mj 0 _mj_dir)
    list(GET _mj 1 _mj_lib)
    if(EXISTS "${_mj_dir}/include/mujoco/mujoco.h")
      set(_mj_ok ON)
      message(STATUS "smic bench: MuJoCo from ${_mj_lib}")
    endif()
  endif()
  if(NOT _mj_ok AND SMIC_BENCH_MUJOCO STREQUAL "ON")
    message(FATAL_ERROR "SMIC_BENCH_MUJOCO=ON but `import mujoco` (with include/ and libmujoco.so) failed")
  endif()
endif()

function(smic_bench_target name)
  add_executable(${name} bench_main.cpp harness.cpp fixture.cpp)
  target_link_libraries(${name} PRIVATE smic_core)
  target_compile_definitions(${name} PRIVATE ${_defs})
  target_compile_options(${name} PRIVATE -Wall -Wextra)
  if(_mj_ok)
    target_compile_definitions(${name} PRIVATE SMIC_BENCH_MUJOCO=1)
    target_include_directories(${name} PRIVATE "${_mj_dir}/include")
    target_link_libraries(${name} PRIVATE "${_mj_lib}")
    set_target_properties(${name} PROPERTIES BUILD_RPATH "${_mj_dir}")
  endif()
endfunction()

smic_bench_target(smic_bench_builtin)

# a bare step loop for profilers (callgrind): no harness in the counts
add_executable(smic_profile profile_step.cpp fixture.cpp)
target_link_libraries(smic_profile PRIVATE smic_core)
target_compile_options(smic_profile PRIVATE -Wall -Wextra -g)

set(SMIC_BENCH_GOOGLE AUTO CACHE STRING "Build the Google Benchmark variant (ON, OFF, AUTO)")
if(NOT SMIC_BENCH_GOOGLE STREQUAL "OFF")
  if(SMIC_BENCH_GOOGLE STREQUAL "ON")
    find_package(benchmark REQUIRED)
  else()
    find_package(benchmark QUIET)
  endif()
  if(benchmark_FOUND)
    smic_bench_target(smic_bench_gbench)
    target_compile_definitions(smic_bench_gbench PRIVATE SMIC_BENCH_GBENCH=1)
    target_link_libraries(smic_bench_gbench PRIVATE benchmark::benchmark)
    message(STATUS "smic bench: Google Benchmark ${benchmark_VERSION}")
  else()
    message(STATUS "smic bench: Google Benchmark not found; only the built-in harness")
  endif()
endif()
