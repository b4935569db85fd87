# hal: tracker hardware abstraction. The pure IS-900 serial protocol (parser and encoder: bytes
# in, events out; no I/O, no heap, no exceptions) is here now; the serial driver and the
# backends arrive with the hardware-layer issue.
add_library(sparsecap_hal STATIC
  src/is900_protocol.cpp
  src/is900_encoder.cpp
)
add_library(sparsecap::hal ALIAS sparsecap_hal)
target_include_directories(sparsecap_hal PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(sparsecap_hal PUBLIC sparsecap::core sparsecap_libserialport PRIVATE sparsecap_warnings)
target_compile_options(sparsecap_hal PRIVATE -fno-exceptions)
