find_package(benchmark REQUIRED)

add_executable(bench_net_convert bench_net_convert.cpp)
target_link_libraries(bench_net_convert PRIVATE bridge benchmark::benchmark intentloop_warnings)
target_compile_definitions(bench_net_convert PRIVATE INTENTLOOP_CLI="$<TARGET_FILE:intentloop>")
add_dependencies(bench_net_convert intentloop)

add_executable(bench_intents bench_intents.cpp)
target_link_libraries(bench_intents PRIVATE bridge nlohmann_json::nlohmann_json intentloop_warnings)
target_compile_definitions(bench_intents PRIVATE INTENTLOOP_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

add_executable(bench_record bench_record.cpp)
target_link_libraries(bench_record PRIVATE sim SUMO::libsumocpp intentloop_warnings)
target_include_directories(bench_record PRIVATE ${PROJECT_SOURCE_DIR})
target_compile_definitions(bench_record PRIVATE INTENTLOOP_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

add_executable(bench_metrics bench_metrics.cpp)
target_link_libraries(bench_metrics PRIVATE bridge intentloop_warnings)

add_executable(bench_subscriptions bench_subscriptions.cpp)
target_link_libraries(bench_subscriptions PRIVATE sim SUMO::libsumocpp intentloop_warnings)
target_include_directories(bench_subscriptions PRIVATE ${PROJECT_SOURCE_DIR})
target_compile_definitions(bench_subscriptions PRIVATE INTENTLOOP_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
# SUMO's headers are not warning-clean under our flags.
set_source_files_properties(bench_subscriptions.cpp bench_record.cpp PROPERTIES COMPILE_OPTIONS "-Wno-old-style-cast;-Wno-shadow;-Wno-conversion;-Wno-pedantic;-Wno-overloaded-virtual")

add_executable(bench_dds bench_dds.cpp)
target_link_libraries(bench_dds PRIVATE bridge intentloop_warnings)
target_compile_definitions(bench_dds PRIVATE INTENTLOOP_CLI="$<TARGET_FILE:intentloop>")

add_executable(bench_run bench_run.cpp)
target_link_libraries(bench_run PRIVATE sim intentloop_warnings)
target_compile_definitions(bench_run PRIVATE INTENTLOOP_SOURCE_DIR="${PROJECT_SOURCE_DIR}" INTENTLOOP_CLI="$<TARGET_FILE:intentloop>")

add_executable(bench_closed_loop bench_closed_loop.cpp)
target_link_libraries(bench_closed_loop PRIVATE bridge intentloop_warnings)
target_compile_definitions(bench_closed_loop PRIVATE INTENTLOOP_SOURCE_DIR="${PROJECT_SOURCE_DIR}" INTENTLOOP_CLI="$<TARGET_FILE:intentloop>")

add_executable(bench_model bench_model.cpp)
target_link_libraries(bench_model PRIVATE sim intentloop_warnings)
target_compile_definitions(bench_model PRIVATE INTENTLOOP_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

add_executable(bench_python bench_python.cpp)
target_link_libraries(bench_python PRIVATE predictor intentloop_warnings)
target_compile_definitions(bench_python PRIVATE INTENTLOOP_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(bench_python intentloop_python)
set_target_properties(bench_python PROPERTIES BUILD_RPATH "${CMAKE_BINARY_DIR}/lib")

add_executable(bench_womd bench_womd.cpp)
target_link_libraries(bench_womd PRIVATE bridge intentloop_warnings)
target_compile_definitions(bench_womd PRIVATE INTENTLOOP_SOURCE_DIR="${PROJECT_SOURCE_DIR}" INTENTLOOP_CLI="$<TARGET_FILE:intentloop>")
