# A program of someone else's, built against an installed posegen (tests/install/check_install.sh).
cmake_minimum_required(VERSION 3.18)
project(posegen_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
find_package(posegen REQUIRED)
add_executable(consumer consumer.cpp)
target_link_libraries(consumer PRIVATE posegen::core)
