# sparsecap_bvh: BVH reader, ASF/AMC reader (into the same clip), the clip export (through platform/bvh_writer.h, the one BVH writer), clips.tsv manifest reader, and the conversion between
# BVH channels and core skeletons and poses. Host-side (allocates); depends on core and on
# platform (its TextError and number formatting).
# Sources are listed with absolute paths so other targets (the fuzz build in tests/) can compile
# the same files with their own instrumentation.
add_library(sparsecap_bvh STATIC
  ${CMAKE_CURRENT_SOURCE_DIR}/src/text_scan.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/bvh_reader.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/asf_amc_reader.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/bvh_clip_export.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/bvh_pose.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/bvh_repair.cpp
  ${CMAKE_CURRENT_SOURCE_DIR}/src/clip_manifest.cpp
)
target_include_directories(sparsecap_bvh PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(sparsecap_bvh PUBLIC sparsecap::core sparsecap::platform PRIVATE sparsecap_warnings)
