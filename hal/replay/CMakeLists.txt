# Replay of already-parsed tracker frames.
sparsecap_add_library(sparsecap_hal_replay ALIAS sparsecap::hal_replay NO_EXCEPTIONS
  SOURCES
    src/frame_replay_source.cpp
  PUBLIC sparsecap::hal)
