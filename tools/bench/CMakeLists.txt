# sparsecap_heap_counter: the heap counter of the footprint tool and of the allocation suites
# (header only; the program that uses it defines the counting operator new once).
add_library(sparsecap_heap_counter INTERFACE)
target_include_directories(sparsecap_heap_counter INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
# sparsecap-blob-bench: bake, open and kNN benchmarks of the motion database blob (not a test).
add_executable(sparsecap-blob-bench src/blob_bench.cpp)
target_link_libraries(sparsecap-blob-bench PRIVATE sparsecap_blob_builder sparsecap::platform nanoflann::nanoflann
                      CLI11::CLI11 sparsecap_tool_json sparsecap_warnings)
# The frame benchmark behind `sparsecap-tool bench` (per-stage time on real sensor input).
add_library(sparsecap_frame_bench STATIC src/frame_bench.cpp)
target_include_directories(sparsecap_frame_bench PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(sparsecap_frame_bench PUBLIC sparsecap_eval sparsecap_bake sparsecap::platform PRIVATE sparsecap_tool_json sparsecap_warnings)
# sparsecap-footprint: heap, stack and resident memory of start-up and the frame loop (not a test).
add_executable(sparsecap-footprint src/footprint.cpp)
target_link_libraries(sparsecap-footprint PRIVATE sparsecap_heap_counter sparsecap_eval sparsecap::platform CLI11::CLI11 sparsecap_warnings)
target_compile_definitions(sparsecap-footprint PRIVATE SPARSECAP_DEFAULT_MANIFEST="${SPARSECAP_SHARED_DIR}/mocap/clips.tsv")
