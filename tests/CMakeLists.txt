find_package(GTest REQUIRED)
include(GoogleTest)

add_library(test_support STATIC support/nets.cpp support/net_checks.cpp support/dds.cpp support/slurm.cpp)
target_include_directories(test_support PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(test_support PUBLIC bridge nlohmann_json::nlohmann_json GTest::gtest)
target_compile_definitions(test_support PUBLIC
  INTENTLOOP_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  INTENTLOOP_CLI="$<TARGET_FILE:intentloop>"
  CV_PREDICTOR_EXAMPLE="$<TARGET_FILE:cv_predictor_example>"
  # DDS Security's files for the tests: in the build folder, not the user's home.
  INTENTLOOP_TEST_SECURITY_DIR="${CMAKE_BINARY_DIR}/dds-security")

# The test files mirror the source folders. They are built into one program
# per label, by what their tests need to run, so `ctest -L unit` (and
# scripts/test.sh --quick) runs the tests that need no SUMO, torch, DDS or
# Slurm, from a program that does not load them:
#   unit   nothing outside this repository
#   sumo   SUMO's tools or libsumo (nets, recordings, closed-loop runs)
#   model  libtorch (the MTR-style model)
#   dds    Cyclone DDS
#   slurm  a single-node Slurm cluster (and SUMO)
function(intentloop_tests name labels)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE test_support sim GTest::gtest_main intentloop_warnings)
  add_dependencies(${name} intentloop)
  gtest_discover_tests(${name}
    DISCOVERY_TIMEOUT 60
    PROPERTIES LABELS "${labels}" ENVIRONMENT "SUMO_HOME=${INTENTLOOP_SUMO_HOME_DEFAULT}")
endfunction()

intentloop_tests(unit_tests unit
  common/parallel_test.cpp
  common/parse_double_test.cpp
  common/flat_string_map_test.cpp
  predictor/map/lane_graph_test.cpp
  predictor/intents/kmeans_test.cpp
  predictor/baselines_test.cpp
  bridge/metrics/motion_metrics_test.cpp
  bridge/metrics/calibration_test.cpp
  bridge/sumo/body_follower_test.cpp
  bridge/sumo/heading_test.cpp
  bridge/sumo/xml_scanner_test.cpp
  bridge/data/state_tracks_test.cpp
  bridge/data/sample_cutter_test.cpp
  sim/scenario/scenario_test.cpp
  sim/scenario/net_fillet_test.cpp
  sim/scenario/net_wait_points_test.cpp
  sim/traffic/corner_speed_test.cpp
  sim/traffic/maneuver_test.cpp
  sim/traffic/violation_specs_test.cpp
  sim/ego/planner_test.cpp
  sim/ego/pdm_planner_test.cpp
  sim/ego/right_of_way_test.cpp
  sim/ego/closed_loop_metrics_test.cpp
  sim/ego/oracle_test.cpp
  sim/sweep/report_test.cpp
)
# Only what the unit tests' objects use is loaded (sim's archive names SUMO, DDS and HDF5).
target_link_options(unit_tests PRIVATE -Wl,--as-needed)

intentloop_tests(sumo_tests sumo
  predictor/intents/intents_test.cpp
  predictor/baselines_on_nets_test.cpp
  predictor/adaptive_test.cpp
  bridge/sumo/sumo_net_test.cpp
  bridge/sumo/xml_scanner_nets_test.cpp
  bridge/sumo/sumo_net_real_test.cpp
  bridge/sumo/bumper_test.cpp
  bridge/sumo/session_test.cpp
  bridge/sumo/paths_test.cpp
  bridge/data/dataset_test.cpp
  bridge/womd/womd_test.cpp
  sim/scenario/scenario_build_test.cpp
  sim/traffic/corner_speed_in_sumo_test.cpp
  sim/traffic/violations_test.cpp
  sim/record/safety_checks_test.cpp
  sim/record/sampler_test.cpp
  sim/record/record_test.cpp
  sim/eval/eval_test.cpp
  sim/ego/right_of_way_junction_test.cpp
  sim/ego/drive_test.cpp
  sim/cli/cli_test.cpp
)
# Python predictors: the CLI with an embedded interpreter (Debian's python3 and numpy).
intentloop_tests(python_tests python
  predictor/python/python_predictor_test.cpp
)
add_dependencies(python_tests intentloop_python intentloop_module)
target_compile_definitions(python_tests PRIVATE INTENTLOOP_PYTHON_DIR="${CMAKE_BINARY_DIR}/python")
if(INTENTLOOP_SANITIZE)
  # Plain python3 importing our ASan-built module needs ASan's runtime loaded
  # first, and libstdc++ right after it (else ASan cannot intercept C++ throws).
  execute_process(COMMAND ${CMAKE_CXX_COMPILER} -print-file-name=libasan.so OUTPUT_VARIABLE INTENTLOOP_ASAN_LIB
                  OUTPUT_STRIP_TRAILING_WHITESPACE)
  execute_process(COMMAND ${CMAKE_CXX_COMPILER} -print-file-name=libstdc++.so.6 OUTPUT_VARIABLE INTENTLOOP_STDCXX_LIB
                  OUTPUT_STRIP_TRAILING_WHITESPACE)
  target_compile_definitions(python_tests PRIVATE INTENTLOOP_ASAN_RUNTIME="${INTENTLOOP_ASAN_LIB}:${INTENTLOOP_STDCXX_LIB}")
endif()

# bumper_test.cpp drives libsumo directly.
target_link_libraries(sumo_tests PRIVATE SUMO::libsumocpp pugixml::pugixml bridge_womd womd_proto)
set_source_files_properties(bridge/sumo/bumper_test.cpp PROPERTIES COMPILE_OPTIONS "-Wno-old-style-cast;-Wno-shadow;-Wno-conversion;-Wno-pedantic;-Wno-overloaded-virtual")

intentloop_tests(model_tests "model;sumo"
  predictor/model/model_test.cpp
  predictor/model/model_loss_test.cpp
)
# model_loss_test.cpp checks the loss on tensors: the one test that includes torch and links the model library.
target_link_libraries(model_tests PRIVATE torch intentloop_mtr)
set_source_files_properties(predictor/model/model_loss_test.cpp PROPERTIES COMPILE_OPTIONS "-Wno-conversion;-Wno-shadow;-Wno-old-style-cast")

intentloop_tests(dds_tests "dds;sumo"
  bridge/dds/dds_test.cpp
  bridge/dds/dds_isolation_test.cpp
  sim/eval/run_test.cpp
)
# The participant the isolation test runs in its second network namespace.
add_executable(dds_probe support/dds_probe.cpp)
target_link_libraries(dds_probe PRIVATE bridge intentloop_warnings)
target_compile_definitions(dds_tests PRIVATE DDS_PROBE="$<TARGET_FILE:dds_probe>")
add_dependencies(dds_tests dds_probe)

intentloop_tests(sweep_tests "slurm;sumo"
  sim/sweep/sweep_test.cpp
)

# Dependencies point one way (cmake/CheckLayers.cmake): the tree passes, and a
# tree with an upward include fails, so the check can fail.
add_test(NAME Layout.IncludesPointOneWay
  COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -P ${PROJECT_SOURCE_DIR}/cmake/CheckLayers.cmake)
add_test(NAME Layout.AnUpwardIncludeFailsTheCheck
  COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${CMAKE_CURRENT_SOURCE_DIR}/data/layering_bad -P ${PROJECT_SOURCE_DIR}/cmake/CheckLayers.cmake)
set_tests_properties(Layout.IncludesPointOneWay Layout.AnUpwardIncludeFailsTheCheck PROPERTIES LABELS unit)
set_tests_properties(Layout.AnUpwardIncludeFailsTheCheck PROPERTIES
  PASS_REGULAR_EXPRESSION "predictor/upward.hpp: #include \"sim/scenario/scenario.hpp\" \\(predictor/ may not include")

# The parsers fuzzed briefly on their corpora (tests/fuzz/README.md): clang's
# libFuzzer against this build's libraries, so not in the sanitizer build
# (two ASan runtimes). The raw-bytes dataset harness is left out: it finds
# HDF5's own faults (the README); the structure-aware one runs.
if(NOT INTENTLOOP_SANITIZE)
  add_test(NAME Fuzz.TheNetScenarioMessageAndDatasetParsersSurviveTheirFuzzers
    COMMAND ${PROJECT_SOURCE_DIR}/tests/fuzz/run.sh --seconds 5 --only net,scenario,messages,dataset_fields)
  set_tests_properties(Fuzz.TheNetScenarioMessageAndDatasetParsersSurviveTheirFuzzers PROPERTIES
    LABELS fuzz ENVIRONMENT "BUILD=${CMAKE_BINARY_DIR};SUMO_HOME=${INTENTLOOP_SUMO_HOME_DEFAULT}" TIMEOUT 900)
endif()

if(INTENTLOOP_BUILD_BENCHMARKS)
  add_subdirectory(bench)
endif()
