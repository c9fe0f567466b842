find_package(benchmark REQUIRED)
add_executable(bench_collision bench_collision.cpp)
target_link_libraries(bench_collision PRIVATE armada armada_options benchmark::benchmark)
