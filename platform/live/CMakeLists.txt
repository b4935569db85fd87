# platform/live: the on-board capture daemon `sparsecap run` (docs/run.md): tracker source ->
# calibration -> reconstruction -> VMC (liblo) and a crash-safe BVH take; its TOML config.
sparsecap_add_library(sparsecap_live ALIAS sparsecap::live
  SOURCES
    src/run_config.cpp
    src/vmc_sender.cpp
    src/bvh_recorder.cpp
    src/status_line.cpp
    src/board.cpp
    src/capture_daemon.cpp
    src/control_input.cpp
    src/live_calibration.cpp
  PUBLIC sparsecap::core sparsecap::hal sparsecap::hal_is900 sparsecap::platform
  PRIVATE sparsecap_liblo tomlplusplus::tomlplusplus)
