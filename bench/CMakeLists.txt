find_package(benchmark REQUIRED)
add_executable(bench_collision bench_collision.cpp)
target_link_libraries(bench_collision PRIVATE armada armada_options benchmark::benchmark)
# The vectorized team kinematics is internal (cpp/src); its benchmark reads the header there.
target_include_directories(bench_collision PRIVATE ${CMAKE_SOURCE_DIR}/cpp/src)
add_executable(bench_env bench_env.cpp)
target_link_libraries(bench_env PRIVATE armada armada_options benchmark::benchmark)
