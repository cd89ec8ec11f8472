# Hand-written core (C++/Eigen) and the pybind11 module.
add_library(smic_core STATIC src/registry.cpp src/data.cpp src/run_options.cpp src/step.cpp src/batch.cpp src/lanes.cpp)
target_include_directories(smic_core PUBLIC "${CMAKE_CURRENT_SOURCE_DIR}/include")
find_package(Threads REQUIRED)
target_link_libraries(smic_core PUBLIC smic_generated Eigen3::Eigen Threads::Threads ${CMAKE_DL_LIBS})
# online metrics: keep a*b+c unfused so they equal the NumPy formulas of metrics.py
set_source_files_properties(src/batch.cpp PROPERTIES COMPILE_OPTIONS -ffp-contract=off)
target_compile_options(smic_core PRIVATE -Wall -Wextra)
add_dependencies(smic_core smic_codegen)

pybind11_add_module(_core MODULE bindings/module.cpp bindings/bind_options.cpp bindings/bind_batch.cpp)
target_link_libraries(_core PRIVATE smic_core)
target_compile_definitions(_core PRIVATE SMIC_VERSION="${SKBUILD_PROJECT_VERSION}")
# provenance of the runs (summary.json, reports: smic.result.provenance): this build's compilers
# and flags; the generated C of the built-ins adds codegen/CMakeLists.txt's per-file options
string(TOUPPER "${CMAKE_BUILD_TYPE}" _smic_build_type)
string(STRIP "${CMAKE_CXX_FLAGS} ${CMAKE_CXX_FLAGS_${_smic_build_type}}" _smic_cxx_flags)
string(STRIP "${CMAKE_C_FLAGS} ${CMAKE_C_FLAGS_${_smic_build_type}}" _smic_c_flags)
if(SMIC_NATIVE)
  string(APPEND _smic_cxx_flags " -march=native")
  string(APPEND _smic_c_flags " -march=native")
endif()
target_compile_definitions(_core PRIVATE
  SMIC_BUILD_TYPE="${CMAKE_BUILD_TYPE}"
  SMIC_CXX_COMPILER="${CMAKE_CXX_COMPILER_ID} ${CMAKE_CXX_COMPILER_VERSION}"
  SMIC_CXX_FLAGS="${_smic_cxx_flags}"
  SMIC_C_COMPILER="${CMAKE_C_COMPILER_ID} ${CMAKE_C_COMPILER_VERSION}"
  SMIC_C_FLAGS="${_smic_c_flags}")
install(TARGETS _core DESTINATION smic)
install(DIRECTORY "${SMIC_GEN_DIR}/" DESTINATION smic/manifests FILES_MATCHING PATTERN "manifest.json")

# Reliability builds (off for pip): C++ tests and sanitizers, see cpp/tests/README.md.
option(SMIC_BUILD_TESTS "Build the C++ tests (cpp/tests; not installed)" OFF)
set(SMIC_SANITIZE "" CACHE STRING "Sanitizers for the core, the generated code, the module and the tests, e.g. address,undefined")
if(SMIC_SANITIZE)
  include("${PROJECT_SOURCE_DIR}/cmake/Sanitizers.cmake")
  smic_sanitize(smic_generated smic_core _core)
  smic_sanitize_at_O0(smic_generated)
endif()
if(SMIC_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
