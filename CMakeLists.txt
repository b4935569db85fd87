cmake_minimum_required(VERSION 3.22)
project(sparsecap VERSION 0.1.0 LANGUAGES CXX)

# sparsecap: full-body motion reconstruction from sparse 6-DOF trackers.
# Layers (dependencies point down only):
#   tools/    host programs (BVH import, bake, eval); may allocate and throw
#   platform/ the board: OS services (mmap, clocks), the capture daemon (live/), replay (replay/)
#   hal/      tracker hardware abstraction (IS-900 protocol, backends)
#   core/     runtime library: math, skeleton, pose, FK; no heap after init, no exceptions

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(SPARSECAP_BUILD_TOOLS "Build the host-side tools (BVH import, sparsecap-tool)" ON)
option(SPARSECAP_BUILD_TESTS "Build the doctest suites and register them with ctest" ON)
option(SPARSECAP_WERROR "Treat warnings as errors" ON)
set(SPARSECAP_SANITIZE "" CACHE STRING "Sanitizers to build with, e.g. address,undefined")
set(SPARSECAP_SHARED_DIR "${CMAKE_CURRENT_SOURCE_DIR}/../shared" CACHE PATH
    "The shared folder with mocap/ (read in place, never copied)")

include(cmake/SparsecapDependencies.cmake)
include(cmake/SparsecapWarnings.cmake)
include(cmake/SparsecapLibrary.cmake)

if(SPARSECAP_SANITIZE)
  add_compile_options(-fsanitize=${SPARSECAP_SANITIZE} -fno-sanitize-recover=all -fno-omit-frame-pointer)
  add_link_options(-fsanitize=${SPARSECAP_SANITIZE})
endif()

add_subdirectory(core)
add_subdirectory(platform)
add_subdirectory(hal)
if(SPARSECAP_BUILD_TOOLS)
  add_subdirectory(tools)
endif()
if(SPARSECAP_BUILD_TESTS)
  if(NOT SPARSECAP_BUILD_TOOLS)
    message(FATAL_ERROR "SPARSECAP_BUILD_TESTS needs SPARSECAP_BUILD_TOOLS (the tests read BVH through tools/)")
  endif()
  enable_testing()
  add_subdirectory(tests)
endif()

