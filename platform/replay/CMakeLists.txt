# platform/replay: the offline side of the board program, `sparsecap replay`: the tracker
# recording CSV reader (docs/recording-format.md), the session calibration (the T-pose hold
# found by the live detector, then every step calibrated); its BVH take is platform's
# bvh_writer.h. tools/sim and
# tools/eval build on it; it uses nothing of tools/. Allocates, never throws.
sparsecap_add_library(sparsecap_replay ALIAS sparsecap::replay NO_EXCEPTIONS
  SOURCES
    src/recording.cpp
    src/session.cpp
  PUBLIC sparsecap::core sparsecap::platform)
