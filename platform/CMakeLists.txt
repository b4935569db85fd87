# platform: operating-system services the board build needs (file mapping, clocks).
add_library(sparsecap_platform INTERFACE)
add_library(sparsecap::platform ALIAS sparsecap_platform)
target_include_directories(sparsecap_platform INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(sparsecap_platform INTERFACE sparsecap::core)
