# hal: tracker hardware abstraction (docs/hal.md). The interface and the pure IS-900 protocol
# (parser and encoder: bytes in, events out; no I/O, no heap, no exceptions) are sparsecap_hal;
# each backend is one folder and one static library beside it (Monado style), picked by the
# caller at link time:
#   is900/   sparsecap_hal_is900   the IS-900 serial driver (libserialport or termios), raw
#                                  byte capture and its replay
#   replay/  sparsecap_hal_replay  replay of parsed frames (e.g. a CSV recording read by
#                                  platform/replay)
#   fake/    sparsecap_hal_fake    deterministic synthetic or fixed samples
sparsecap_add_library(sparsecap_hal ALIAS sparsecap::hal NO_EXCEPTIONS
  SOURCES
    src/is900_protocol.cpp
    src/is900_encoder.cpp
    src/tracker_source.cpp
  PUBLIC sparsecap::core)

add_subdirectory(is900)
add_subdirectory(replay)
add_subdirectory(fake)
