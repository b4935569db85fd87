# platform: operating-system services the board build needs (file mapping, clocks, text files)
# and the one BVH writer (clip export, replay take, live take).
add_library(sparsecap_platform STATIC
  src/mapped_file.cpp
  src/database.cpp
  src/text_error.cpp
  src/text_file.cpp
  src/bvh_writer.cpp
  src/calibration_report.cpp
  src/session_start.cpp
  src/humanoid_bone_map.cpp
)
add_library(sparsecap::platform ALIAS sparsecap_platform)
target_include_directories(sparsecap_platform PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(sparsecap_platform PUBLIC sparsecap::core PRIVATE sparsecap_warnings)
target_compile_options(sparsecap_platform PRIVATE -fno-exceptions)

add_subdirectory(live)
add_subdirectory(replay)
add_subdirectory(console)
add_subdirectory(app)
