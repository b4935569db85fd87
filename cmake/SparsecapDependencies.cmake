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

# xxHash (the blob checksums, core/src/blob_hash.cpp) is used header-only (XXH_INLINE_ALL): no
# library to link, so a cross build takes the host's header like Eigen's.
find_path(SPARSECAP_XXHASH_INCLUDE_DIR xxhash.h)
if(NOT SPARSECAP_XXHASH_INCLUDE_DIR)
  message(FATAL_ERROR "sparsecap needs xxhash.h: install the Debian package 'libxxhash-dev' "
                      "(apt-get install libxxhash-dev) and configure again.")
endif()
add_library(sparsecap_xxhash INTERFACE)
target_include_directories(sparsecap_xxhash SYSTEM INTERFACE ${SPARSECAP_XXHASH_INCLUDE_DIR})

# A library without a CMake config, found by header and library (multiarch aware), as the
# INTERFACE target `target`; a configure error naming the packages when either is missing.
function(sparsecap_find_by_header target header library_names packages)
  find_path(${target}_INCLUDE_DIR ${header})
  find_library(${target}_LIBRARY NAMES ${library_names})
  if(NOT ${target}_INCLUDE_DIR OR NOT ${target}_LIBRARY)
    message(FATAL_ERROR "sparsecap needs ${header}: install ${packages} and configure again.")
  endif()
  add_library(${target} INTERFACE)
  target_include_directories(${target} SYSTEM INTERFACE ${${target}_INCLUDE_DIR})
  target_link_libraries(${target} INTERFACE ${${target}_LIBRARY})
endfunction()

# libserialport ships no CMake config.
sparsecap_find_by_header(sparsecap_libserialport libserialport.h serialport
                         "the Debian package 'libserialport-dev' (for a cross build: libserialport-dev:<arch>)")

# CLI11 (header-only) parses the command lines of the board program and of the tools.
sparsecap_require_package(CLI11 libcli11-dev CONFIG)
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
  sparsecap_find_by_header(sparsecap_liblo lo/lo.h "lo;liblo.so.7"
                           "the Debian package 'liblo-dev' (for a cross build: liblo-dev on the host and liblo7:<arch>)")
endif()
sparsecap_require_package(tomlplusplus libtomlplusplus-dev CONFIG)

# nlohmann/json (header-only) writes the tools' JSON outputs (eval --json, the benches).
if(SPARSECAP_BUILD_TOOLS)
  sparsecap_require_package(nlohmann_json nlohmann-json3-dev CONFIG)
endif()

# The operator's console (platform/console): cpp-httplib, which Debian ships as a header and a
# compiled library (libcpp-httplib-dev, found through pkg-config for its OpenSSL/zlib/brotli
# definitions, which the header's classes depend on). A cross build for a board goes without
# the console (`sparsecap run --http` then says so) unless SPARSECAP_CONSOLE is forced ON.
if(PKG_CONFIG_FOUND)
  pkg_check_modules(HTTPLIB QUIET IMPORTED_TARGET cpp-httplib)
endif()
if(HTTPLIB_FOUND AND NOT CMAKE_CROSSCOMPILING)
  set(SPARSECAP_CONSOLE ON CACHE BOOL "Build the operator's console (sparsecap run --http)")
else()
  set(SPARSECAP_CONSOLE OFF CACHE BOOL "Build the operator's console (sparsecap run --http)")
endif()
if(SPARSECAP_CONSOLE)
  if(NOT HTTPLIB_FOUND)
    message(FATAL_ERROR "sparsecap's console needs httplib.h: install the Debian package 'libcpp-httplib-dev' and configure again.")
  endif()
  add_library(sparsecap_httplib INTERFACE)
  target_link_libraries(sparsecap_httplib INTERFACE PkgConfig::HTTPLIB)
endif()
