# The IS-900 serial driver: transports (libserialport; termios for ptys), bring-up, watchdog and
# reconnect state machine, frame assembly, raw capture and its replay.
sparsecap_add_library(sparsecap_hal_is900 ALIAS sparsecap::hal_is900 NO_EXCEPTIONS
  SOURCES
    src/serial_transport.cpp
    src/is900_frames.cpp
    src/is900_source.cpp
    src/is900_capture.cpp
  PUBLIC sparsecap::hal
  PRIVATE sparsecap_libserialport)
