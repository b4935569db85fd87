# Warning flags for sparsecap's own targets (not for dependencies).
add_library(sparsecap_warnings INTERFACE)
target_compile_options(sparsecap_warnings INTERFACE -Wall -Wextra -Wpedantic -Wshadow
                       -Wnon-virtual-dtor -Wcast-align -Woverloaded-virtual)
if(SPARSECAP_WERROR)
  target_compile_options(sparsecap_warnings INTERFACE -Werror)
endif()
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
  # GCC 12 reports false -Wrestrict / -Warray-bounds in libstdc++'s std::string at -O2 and above
  # (GCC bug 105329, fixed in 13).
  target_compile_options(sparsecap_warnings INTERFACE -Wno-restrict)
endif()
