# sparsecap_take_check: accuracy of a live take against the clip the trackers played
# (`sparsecap-tool take-accuracy`, the demo, the daemon's tests).
add_library(sparsecap_take_check STATIC src/take_accuracy.cpp)
target_include_directories(sparsecap_take_check PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(sparsecap_take_check PUBLIC sparsecap::core sparsecap_bvh PRIVATE sparsecap::live sparsecap_warnings)
