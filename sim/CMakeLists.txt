# sim: scenarios, violations, ego, runs and sweeps, figures, and the intentloop CLI.
add_library(sim
  scenario/scenario.cpp
  scenario/net_fillet.cpp
  scenario/net_turnarounds.cpp
  scenario/net_wait_points.cpp
  scenario/net_xml.cpp
  traffic/corner_speed.cpp
  traffic/maneuver.cpp
  traffic/violations/injector.cpp
  traffic/violations/road.cpp
  traffic/violations/illegal_uturn.cpp
  traffic/violations/lane_cut.cpp
  traffic/violations/offroad.cpp
  traffic/violations/speeding.cpp
  traffic/violations/red_light.cpp
  record/record.cpp
  record/run_sampler.cpp
  record/safety_checks.cpp
  eval/eval.cpp
  eval/scored_dataset.cpp
  eval/fit_adaptive.cpp
  eval/train.cpp
  eval/live_scoring.cpp
  eval/run.cpp
  ego/planner.cpp
  ego/pdm_planner.cpp
  ego/right_of_way.cpp
  ego/closed_loop_metrics.cpp
  ego/drive.cpp
  ego/jaywalker.cpp
  ego/oracle.cpp
  ego/route_path.cpp
  sweep/sweep.cpp
  sweep/report.cpp
  viz/figure.cpp
  viz/map_view.cpp
  viz/intents_view.cpp
  viz/replay.cpp
  demo/demo.cpp
)
target_include_directories(sim PUBLIC ${PROJECT_SOURCE_DIR})
find_package(Threads REQUIRED)
target_link_libraries(sim PUBLIC bridge predictor nlohmann_json::nlohmann_json Threads::Threads PRIVATE bridge_womd PkgConfig::CAIRO yaml-cpp pugixml::pugixml intentloop_warnings)

# The CLI in two programs (sim/cli/command_table.hpp): the core runs every
# command and links everything; the front, build/intentloop, is what users
# start. It runs `map info`, --help and --version itself and execs the core for
# the rest, so those start without loading SUMO, DDS, HDF5, cairo or torch.
set(INTENTLOOP_CLI_COMMANDS
  cli/command_table.cpp
  cli/map_info_command.cpp
)
add_executable(intentloop-core
  cli/main.cpp
  ${INTENTLOOP_CLI_COMMANDS}
  cli/demo_command.cpp
  cli/drive_command.cpp
  cli/sweep_commands.cpp
  cli/train_command.cpp
  cli/womd_commands.cpp
  cli/eval_commands.cpp
  cli/intents_commands.cpp
  cli/map_commands.cpp
  cli/predictor_commands.cpp
  cli/sumo_commands.cpp
)
target_link_libraries(intentloop-core PRIVATE sim bridge_womd CLI11::CLI11 intentloop_warnings)
target_compile_definitions(intentloop-core PRIVATE INTENTLOOP_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
# The model library is loaded at run time, not linked: build it with the core.
add_dependencies(intentloop-core intentloop_mtr intentloop_python)
# $ORIGIN paths, so the build folder can be copied (results/models/campaign.sh).
set_target_properties(intentloop-core PROPERTIES
  RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/libexec
  BUILD_RPATH_USE_ORIGIN ON
  BUILD_RPATH "$ORIGIN/../lib")

add_library(intentloop_front_objects OBJECT cli/front_main.cpp ${INTENTLOOP_CLI_COMMANDS})
# Linked only for their headers and definitions: an object library links nothing.
target_link_libraries(intentloop_front_objects PRIVATE bridge predictor CLI11::CLI11 intentloop_warnings)
target_compile_definitions(intentloop_front_objects PRIVATE INTENTLOOP_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_executable(intentloop $<TARGET_OBJECTS:intentloop_front_objects>)
add_dependencies(intentloop intentloop-core)
# The brief promises build/intentloop.
set_target_properties(intentloop PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
if(INTENTLOOP_SANITIZE)
  # ASan needs its shared runtime: the sanitizer build's front stays dynamic.
  target_link_libraries(intentloop PRIVATE bridge predictor)
  # Only what the front's own objects use is kept (bridge's archive names SUMO, DDS and HDF5).
  target_link_options(intentloop PRIVATE -Wl,--as-needed)
  set_target_properties(intentloop PROPERTIES BUILD_RPATH_USE_ORIGIN ON BUILD_RPATH "$ORIGIN/lib")
else()
  # Static (static-pie, so still address-randomised): loading libstdc++ and our
  # shared libraries took 2.5 of --help's 4 ms and 4 of map info's 23 ms on
  # Berlin (tests/bench/BENCHMARKS.md). The archive holds the objects the
  # shared libraries are made of, compiled once; the linker takes from it only
  # what the front calls (the net reader and the lane graph), so SUMO, DDS and
  # HDF5 stay out.
  add_library(intentloop_front_archive STATIC
    $<TARGET_OBJECTS:bridge> $<TARGET_OBJECTS:predictor> $<TARGET_OBJECTS:common>)
  target_link_libraries(intentloop PRIVATE intentloop_front_archive)
  target_link_options(intentloop PRIVATE -static-pie)
endif()
target_compile_definitions(sim PRIVATE INTENTLOOP_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
