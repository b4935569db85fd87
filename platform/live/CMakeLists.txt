# platform/live: the on-board capture daemon `sparsecap run` (docs/run.md): tracker source ->
# calibration -> reconstruction -> VMC (liblo) and a crash-safe BVH take; its TOML config.
add_library(sparsecap_live STATIC
  src/run_config.cpp
  src/vmc_sender.cpp
  src/bvh_recorder.cpp
  src/status_line.cpp
  src/board.cpp
  src/capture_daemon.cpp
  src/control_input.cpp
  src/live_calibration.cpp
)
add_library(sparsecap::live ALIAS sparsecap_live)
target_include_directories(sparsecap_live PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(sparsecap_live
  PUBLIC sparsecap::core sparsecap::hal sparsecap::hal_is900 sparsecap::platform
  PRIVATE sparsecap_liblo tomlplusplus::tomlplusplus sparsecap_warnings)
