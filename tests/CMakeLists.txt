find_package(GTest REQUIRED)
include(GoogleTest)

add_library(test_support STATIC support/nets.cpp support/net_checks.cpp support/dds.cpp support/slurm.cpp)
target_include_directories(test_support PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(test_support PUBLIC bridge nlohmann_json::nlohmann_json GTest::gtest)
target_compile_definitions(test_support PUBLIC
  INTENTLOOP_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  INTENTLOOP_CLI="$<TARGET_FILE:intentloop>"
  CV_PREDICTOR_EXAMPLE="$<TARGET_FILE:cv_predictor_example>")

add_executable(intentloop_tests
  lane_graph_test.cpp
  motion_metrics_test.cpp
  safety_checks_test.cpp
  violations_test.cpp
  scoring_test.cpp
  sumo_net_test.cpp
  sumo_net_real_test.cpp
  bridge_test.cpp
  bumper_test.cpp
  corner_speed_test.cpp
  body_shape_test.cpp
  cli_test.cpp
  intents_test.cpp
  kmeans_test.cpp
  parallel_test.cpp
  dds_test.cpp
  run_test.cpp
  ego_test.cpp
  pdm_planner_test.cpp
  drive_test.cpp
  sweep_test.cpp
  model_test.cpp
  model_loss_test.cpp
)
target_link_libraries(intentloop_tests PRIVATE test_support sim SUMO::libsumocpp pugixml::pugixml GTest::gtest_main intentloop_warnings)
# model_loss_test.cpp checks the loss on tensors: the one test that includes torch.
target_link_libraries(intentloop_tests PRIVATE torch)
set_source_files_properties(model_loss_test.cpp PROPERTIES COMPILE_OPTIONS "-Wno-conversion;-Wno-shadow;-Wno-old-style-cast")
set_source_files_properties(bumper_test.cpp PROPERTIES COMPILE_OPTIONS "-Wno-old-style-cast;-Wno-shadow;-Wno-conversion;-Wno-pedantic;-Wno-overloaded-virtual")
add_dependencies(intentloop_tests intentloop)
gtest_discover_tests(intentloop_tests
  DISCOVERY_TIMEOUT 60
  PROPERTIES ENVIRONMENT "SUMO_HOME=${INTENTLOOP_SUMO_HOME_DEFAULT}")

if(INTENTLOOP_BUILD_BENCHMARKS)
  add_subdirectory(bench)
endif()
