cmake_minimum_required(VERSION 3.25)
# C is enabled because Cyclone DDS's idlc generates C sources for the message types.
project(intentloop VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

option(INTENTLOOP_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(INTENTLOOP_BUILD_TESTS "Build the GoogleTest suite" ON)
option(INTENTLOOP_BUILD_BENCHMARKS "Build the Google Benchmark programs under tests/bench" ON)

include(cmake/Warnings.cmake)
include(cmake/Sanitizers.cmake)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(pugixml REQUIRED)
find_package(nanoflann REQUIRED)
find_package(nlohmann_json REQUIRED)
find_package(CLI11 CONFIG REQUIRED)
find_package(SUMO REQUIRED CONFIG)
find_package(yaml-cpp REQUIRED)
find_package(HDF5 REQUIRED COMPONENTS C)
# libtorch (CPU) for the learned model: only libintentloop_mtr.so links it (predictor/CMakeLists.txt).
find_package(Torch REQUIRED)
# Python predictors: only libintentloop_python.so embeds the interpreter (predictor/python/).
# Debian's python3, whose numpy and torch a Python predictor imports: another
# python3 (pyenv, a venv) may come first on PATH.
if(NOT DEFINED Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python3_EXECUTABLE /usr/bin/python3)
endif()
find_package(Python3 REQUIRED COMPONENTS Interpreter Development)
find_package(pybind11 CONFIG REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(CAIRO REQUIRED IMPORTED_TARGET cairo)

# Where the SUMO tools live; the code reads SUMO_HOME at run time and falls back to this.
set(INTENTLOOP_SUMO_HOME_DEFAULT "/usr/share/sumo" CACHE PATH "SUMO_HOME used when the environment has none")

# Our shared libraries (common, predictor, the model's torch half) in one
# folder, where the model loader looks for libintentloop_mtr.so.
set(CMAKE_LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/lib)

# Dependencies point one way (cmake/CheckLayers.cmake): checked on every build.
add_custom_target(check_layers ALL
  COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -P ${PROJECT_SOURCE_DIR}/cmake/CheckLayers.cmake
  COMMENT "Checking that includes point one way (common <- predictor <- bridge <- sim)"
  VERBATIM)

add_subdirectory(common)
add_subdirectory(predictor)
add_subdirectory(bridge)
add_subdirectory(sim)

if(INTENTLOOP_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
