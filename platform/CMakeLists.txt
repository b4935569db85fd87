# platform: operating-system services the board build needs (file mapping, clocks, text files)
# and the one BVH writer (clip export, replay take, live take).
sparsecap_add_library(sparsecap_platform ALIAS sparsecap::platform NO_EXCEPTIONS
  SOURCES
    src/mapped_file.cpp
    src/database.cpp
    src/text_error.cpp
    src/text_file.cpp
    src/bvh_writer.cpp
    src/calibration_report.cpp
    src/session_start.cpp
    src/humanoid_bone_map.cpp
  PUBLIC sparsecap::core)

add_subdirectory(live)
add_subdirectory(replay)
add_subdirectory(console)
add_subdirectory(app)
