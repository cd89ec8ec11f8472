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
