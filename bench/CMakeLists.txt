add_executable(posegen_bench bench_main.cpp)
target_link_libraries(posegen_bench PRIVATE posegen_core benchmark::benchmark)
