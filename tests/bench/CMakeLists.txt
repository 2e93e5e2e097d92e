find_package(benchmark REQUIRED)

add_executable(bench_net_convert bench_net_convert.cpp)
target_link_libraries(bench_net_convert PRIVATE bridge benchmark::benchmark intentloop_warnings)
