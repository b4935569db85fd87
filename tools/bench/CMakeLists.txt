# sparsecap-blob-bench: bake, open and kNN benchmarks of the motion database blob (not a test).
add_executable(sparsecap-blob-bench blob_bench.cpp)
target_link_libraries(sparsecap-blob-bench PRIVATE sparsecap_blob_builder sparsecap::platform nanoflann::nanoflann
                      CLI11::CLI11 sparsecap_warnings)
