find_package(benchmark REQUIRED)
add_executable(mfm_bench_io bench_io.cpp)
target_link_libraries(mfm_bench_io PRIVATE mfm::mfm benchmark::benchmark)
target_compile_definitions(mfm_bench_io PRIVATE MFM_BENCH_DATA_DIR="${MFM_DATA_DIR}")
