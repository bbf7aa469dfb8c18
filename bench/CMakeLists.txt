add_executable(posegen_bench bench_main.cpp)
target_link_libraries(posegen_bench PRIVATE posegen_core benchmark::benchmark)
posegen_reuse_precompiled_headers(posegen_bench)
posegen_use_tcmalloc(posegen_bench)

# A measurement behind results/humanact12/README.md, not a benchmark: the class prior against
# E_f's aggregate posterior.
add_executable(posegen_initial_prior_fit initial_prior_fit.cpp)
target_link_libraries(posegen_initial_prior_fit PRIVATE posegen_core)
posegen_reuse_precompiled_headers(posegen_initial_prior_fit)
