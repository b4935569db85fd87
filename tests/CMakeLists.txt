# Test suites (doctest). Each suite is one executable and one ctest test; under a cross build
# ctest runs it through CMAKE_CROSSCOMPILING_EMULATOR (qemu), so plain `ctest` works.
#
# sparsecap_add_test(NAME SOURCES... [LIBS...] [NEEDS_SHARED])
#   NEEDS_SHARED: the suite reads ../shared/mocap; without it the suite prints why and exits
#   77, which ctest reports as skipped.

add_library(sparsecap_test_main STATIC test_main.cpp)
target_link_libraries(sparsecap_test_main PUBLIC doctest::doctest sparsecap::core sparsecap_warnings)
target_compile_definitions(sparsecap_test_main PUBLIC
  SPARSECAP_SHARED_DIR="${SPARSECAP_SHARED_DIR}"
  SPARSECAP_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_include_directories(sparsecap_test_main PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})

function(sparsecap_add_test name)
  cmake_parse_arguments(ARG "NEEDS_SHARED" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES} ${CMAKE_CURRENT_FUNCTION_LIST_DIR}/suite_flags.cpp)
  target_link_libraries(${name} PRIVATE sparsecap_test_main ${ARG_LIBS})
  if(ARG_NEEDS_SHARED)
    target_compile_definitions(${name} PRIVATE SPARSECAP_TEST_NEEDS_SHARED=1)
  endif()
  add_test(NAME ${name} COMMAND ${name})
  set_tests_properties(${name} PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 1500)
endfunction()

sparsecap_add_test(test_core_math SOURCES test_core_math.cpp)
sparsecap_add_test(test_sensor_features SOURCES test_sensor_features.cpp)
