# sparsecap_blob_builder: host-side writer of the motion database blob (docs/blob-format.md):
# PCA, nanoflann kd-tree flattened into index-addressed records, checksummed sections; and a
# synthetic database for tests and benchmarks. Allocates and throws; depends on core.
add_library(sparsecap_blob_builder STATIC
  src/blob_builder.cpp
  src/blob_retargeting.cpp
  src/synthetic_database.cpp
)
target_include_directories(sparsecap_blob_builder PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(sparsecap_blob_builder PUBLIC sparsecap::core PRIVATE nanoflann::nanoflann sparsecap_warnings)
# Bakes are bit-reproducible across IEEE-754 machines only without fused multiply-adds.
target_compile_options(sparsecap_blob_builder PRIVATE -ffp-contract=off)
