# A tiny project that uses an installed armada through find_package, as a C++ user would: the
# core (armada::armada, no libtorch) and the learning kernels (armada::learn, with libtorch).
cmake_minimum_required(VERSION 3.20)
project(armada_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
find_package(armada CONFIG REQUIRED COMPONENTS learn)
add_executable(armada_consumer main.cpp)
target_link_libraries(armada_consumer PRIVATE armada::armada)
add_executable(armada_learn_consumer learn_main.cpp)
target_link_libraries(armada_learn_consumer PRIVATE armada::learn)
