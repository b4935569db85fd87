# platform/replay: the offline side of the board program, `sparsecap replay`: the tracker
# recording CSV reader (docs/recording-format.md), the session calibration (the T-pose hold
# found by the live detector, then every step calibrated); its BVH take is platform's
# bvh_writer.h. tools/sim and
# tools/eval build on it; it uses nothing of tools/. Allocates, never throws.
add_library(sparsecap_replay STATIC
  src/recording.cpp
  src/session.cpp
)
add_library(sparsecap::replay ALIAS sparsecap_replay)
target_include_directories(sparsecap_replay PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(sparsecap_replay PUBLIC sparsecap::core sparsecap::platform PRIVATE sparsecap_warnings)
target_compile_options(sparsecap_replay PRIVATE -fno-exceptions)
