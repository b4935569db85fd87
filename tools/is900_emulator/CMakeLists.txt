# sparsecap_is900_emulator: the IS-900 tracker emulator of `sparsecap-tool sim-is900`
# (docs/is900-emulator.md): a pure protocol state machine (is900_emulator.h) over the hal encoder,
# the clip playback through the sensor simulator (clip_playback.h), and the pty glue with its
# real-time loop (pty_link.h). Host-side; POSIX.
add_library(sparsecap_is900_emulator STATIC
  src/is900_emulator.cpp
  src/faults.cpp
  src/box_config.cpp
  src/clip_playback.cpp
  src/recording_playback.cpp
  src/pty_link.cpp
)
target_include_directories(sparsecap_is900_emulator PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(sparsecap_is900_emulator PUBLIC sparsecap::hal sparsecap_sim PRIVATE sparsecap_bake sparsecap_warnings)
