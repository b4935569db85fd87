# The IS-900 serial driver: transports (libserialport; termios for ptys), bring-up, watchdog and
# reconnect state machine, frame assembly, raw capture and its replay.
add_library(sparsecap_hal_is900 STATIC
  src/serial_transport.cpp
  src/is900_frames.cpp
  src/is900_source.cpp
  src/is900_capture.cpp
)
add_library(sparsecap::hal_is900 ALIAS sparsecap_hal_is900)
target_include_directories(sparsecap_hal_is900 PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(sparsecap_hal_is900 PUBLIC sparsecap::hal PRIVATE sparsecap_libserialport sparsecap_warnings)
target_compile_options(sparsecap_hal_is900 PRIVATE -fno-exceptions)
