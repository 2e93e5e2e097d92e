# sim: scenarios, violations, ego, runs and sweeps, figures, and the intentloop CLI.
add_library(sim
  eval.cpp
  train.cpp
  figure.cpp
  intents_view.cpp
  map_view.cpp
  progress.cpp
  record.cpp
  run_sampler.cpp
  corner_speed.cpp
  live_scoring.cpp
  run.cpp
  safety_checks.cpp
  scenario.cpp
  maneuver.cpp
  net_fillet.cpp
  ego/planner.cpp
  ego/pdm_planner.cpp
  ego/right_of_way.cpp
  ego/closed_loop_metrics.cpp
  ego/drive.cpp
  ego/jaywalker.cpp
  ego/oracle.cpp
  ego/route_path.cpp
  ego/replay.cpp
  sweep/sweep.cpp
  sweep/report.cpp
  violations/injector.cpp
  violations/road.cpp
  violations/illegal_uturn.cpp
  violations/lane_cut.cpp
  violations/offroad.cpp
  violations/speeding.cpp
  violations/red_light.cpp
)
target_include_directories(sim PUBLIC ${PROJECT_SOURCE_DIR})
find_package(Threads REQUIRED)
target_link_libraries(sim PUBLIC bridge predictor nlohmann_json::nlohmann_json Threads::Threads PRIVATE PkgConfig::CAIRO yaml-cpp pugixml::pugixml intentloop_warnings)

add_executable(intentloop
  cli/main.cpp
  cli/demo_command.cpp
  cli/drive_command.cpp
  cli/sweep_commands.cpp
  cli/train_command.cpp
  cli/eval_commands.cpp
  cli/intents_commands.cpp
  cli/map_commands.cpp
  cli/predictor_commands.cpp
  cli/sumo_commands.cpp
)
target_link_libraries(intentloop PRIVATE sim CLI11::CLI11 intentloop_warnings)
# The brief promises build/intentloop.
set_target_properties(intentloop PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
# The demo's built-in default scenario lives in the source tree.
target_compile_definitions(intentloop PRIVATE INTENTLOOP_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_compile_definitions(sim PRIVATE INTENTLOOP_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
