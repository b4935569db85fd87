# Every dependency comes from a Debian package. A missing one is a configure error that names
# the package to install, never a silent downgrade.

function(sparsecap_require_package name package)
  find_package(${name} ${ARGN} QUIET)
  if(NOT ${name}_FOUND)
    message(FATAL_ERROR "sparsecap needs ${name}: install the Debian package '${package}' "
                        "(apt-get install ${package}) and configure again.")
  endif()
endfunction()

sparsecap_require_package(Eigen3 libeigen3-dev CONFIG)
sparsecap_require_package(nanoflann libnanoflann-dev CONFIG)

# libserialport ships no CMake config; find it by header and library (multiarch aware).
find_path(LIBSERIALPORT_INCLUDE_DIR libserialport.h)
find_library(LIBSERIALPORT_LIBRARY serialport)
if(NOT LIBSERIALPORT_INCLUDE_DIR OR NOT LIBSERIALPORT_LIBRARY)
  message(FATAL_ERROR "sparsecap needs libserialport: install the Debian package "
                      "'libserialport-dev' (for a cross build: libserialport-dev:<arch>).")
endif()
add_library(sparsecap_libserialport INTERFACE)
target_include_directories(sparsecap_libserialport SYSTEM INTERFACE ${LIBSERIALPORT_INCLUDE_DIR})
target_link_libraries(sparsecap_libserialport INTERFACE ${LIBSERIALPORT_LIBRARY})

if(SPARSECAP_BUILD_TOOLS)
  sparsecap_require_package(CLI11 libcli11-dev CONFIG)
endif()
if(SPARSECAP_BUILD_TESTS)
  sparsecap_require_package(doctest doctest-dev CONFIG)
endif()
