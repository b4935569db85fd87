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

# The live daemon (platform/live): liblo for VMC (OSC over UDP) and tomlplusplus for the show's
# config file. liblo-dev is not multiarch co-installable, so a cross build takes the
# architecture-independent headers of the host's liblo-dev and the target's liblo7:<arch>
# library; a native build finds it through pkg-config.
find_package(PkgConfig QUIET)
if(NOT CMAKE_CROSSCOMPILING AND PKG_CONFIG_FOUND)
  pkg_check_modules(LIBLO QUIET IMPORTED_TARGET liblo)
endif()
if(LIBLO_FOUND)
  add_library(sparsecap_liblo INTERFACE)
  target_link_libraries(sparsecap_liblo INTERFACE PkgConfig::LIBLO)
else()
  find_path(LIBLO_INCLUDE_DIR lo/lo.h)
  find_library(LIBLO_LIBRARY NAMES lo liblo.so.7)
  if(NOT LIBLO_INCLUDE_DIR OR NOT LIBLO_LIBRARY)
    message(FATAL_ERROR "sparsecap needs liblo: install the Debian package 'liblo-dev' "
                        "(for a cross build: liblo-dev on the host and liblo7:<arch>).")
  endif()
  add_library(sparsecap_liblo INTERFACE)
  target_include_directories(sparsecap_liblo SYSTEM INTERFACE ${LIBLO_INCLUDE_DIR})
  target_link_libraries(sparsecap_liblo INTERFACE ${LIBLO_LIBRARY})
endif()
sparsecap_require_package(tomlplusplus libtomlplusplus-dev CONFIG)
