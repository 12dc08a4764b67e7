cmake_minimum_required(VERSION 3.22)
project(ffsr_cosim LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

find_package(CycloneDDS REQUIRED)
find_package(Simbody REQUIRED)
find_package(Eigen3 REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(spdlog REQUIRED)
# The test suite (GoogleTest, the integration tests, the tools they use): `bash scripts/setup.sh
# --tests` turns it on; a run needs none of it (scripts/packages-run.txt has no GoogleTest).
option(FFSR_BUILD_TESTS "Build the unit tests and the test tools" ON)
if(FFSR_BUILD_TESTS)
  find_package(GTest REQUIRED)
endif()

add_compile_options(-Wall -Wextra -Wno-unused-parameter)

# The software version (`ffsr --version`, run.json): git describe, refreshed at every build.
set(FFSR_GENERATED_DIR ${CMAKE_BINARY_DIR}/generated)
add_custom_target(ffsr_version ALL
  COMMAND ${CMAKE_COMMAND} -DSRC=${CMAKE_SOURCE_DIR} -DOUT=${FFSR_GENERATED_DIR}/ffsr_version.h
          -P ${CMAKE_SOURCE_DIR}/scripts/version.cmake
  BYPRODUCTS ${FFSR_GENERATED_DIR}/ffsr_version.h
  COMMENT "ffsr version")

add_subdirectory(idl)
add_subdirectory(common)
add_subdirectory(plant_server)
add_subdirectory(controller_clients)
add_subdirectory(orchestrator)
# The run's overview.png (`ffsr run` calls it from beside itself; a Python script).
configure_file(scripts/overview_plot.py ${CMAKE_BINARY_DIR}/bin/ffsr-overview COPYONLY)
# A sweep's plots/ (`ffsr sweep` calls it from beside itself).
configure_file(scripts/sweep_plots.py ${CMAKE_BINARY_DIR}/bin/ffsr-sweep-plots COPYONLY)

if(FFSR_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
