# hal: tracker hardware abstraction. The IS-900 parser, driver and backends arrive with the
# hardware-layer issue; the target exists now so the layering is fixed.
add_library(sparsecap_hal INTERFACE)
add_library(sparsecap::hal ALIAS sparsecap_hal)
target_include_directories(sparsecap_hal INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(sparsecap_hal INTERFACE sparsecap::core sparsecap_libserialport)
