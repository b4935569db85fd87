# The database bake: BVH clips -> sensor features -> blob (through the blob builder).
add_library(sparsecap_bake STATIC src/bake.cpp src/motion_ops.cpp src/global_model_fit.cpp src/retarget.cpp
            src/calibration_tpose.cpp)
target_include_directories(sparsecap_bake PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(sparsecap_bake PUBLIC sparsecap_bvh sparsecap_blob_builder PRIVATE sparsecap_warnings)
