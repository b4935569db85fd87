# Test suites (doctest). Each suite is one executable and one ctest test; under a cross build
# ctest runs it through CMAKE_CROSSCOMPILING_EMULATOR (qemu), so plain `ctest` works.
#
# sparsecap_add_test(NAME SOURCES... [LIBS...] [NEEDS_SHARED])
#   NEEDS_SHARED: the suite reads ../shared/mocap; without it the suite prints why and exits
#   77, which ctest reports as skipped.
#
# Allocation checks: a suite that proves code allocates nothing lists counting_allocator.cpp in
# its SOURCES (the one heap counter of the suites, counting_allocator.h) and defines no
# operator new or malloc of its own. It must be in a program once: it defines malloc (or
# installs the sanitizer hook), so no library a suite links may contain it.

add_library(sparsecap_test_main STATIC test_main.cpp)
target_link_libraries(sparsecap_test_main PUBLIC doctest::doctest sparsecap::core sparsecap_heap_counter sparsecap_warnings)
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

# sparsecap_add_program_suite(NAME [LIBS...] [NEEDS_SHARED])
#   A suite that runs the programs (`sparsecap`, `sparsecap-tool`) as child processes, with
#   run_daemon_test_support.cpp and the programs' paths; the caller adds its ctest tests.
function(sparsecap_add_program_suite name)
  cmake_parse_arguments(ARG "NEEDS_SHARED" "" "LIBS" ${ARGN})
  add_executable(${name} ${name}.cpp run_daemon_test_support.cpp suite_flags.cpp)
  target_link_libraries(${name} PRIVATE sparsecap_test_main ${ARG_LIBS} sparsecap_take_check sparsecap::live sparsecap_liblo)
  if(ARG_NEEDS_SHARED)
    target_compile_definitions(${name} PRIVATE SPARSECAP_TEST_NEEDS_SHARED=1)
  endif()
  target_compile_definitions(${name} PRIVATE
                             SPARSECAP_PROGRAM="$<TARGET_FILE:sparsecap>" SPARSECAP_TOOL_PROGRAM="$<TARGET_FILE:sparsecap-tool>")
  add_dependencies(${name} sparsecap sparsecap-tool)
endfunction()

sparsecap_add_test(test_core_math SOURCES test_core_math.cpp)
sparsecap_add_test(test_sensor_features SOURCES test_sensor_features.cpp)
sparsecap_add_test(test_sensor_filter SOURCES test_sensor_filter.cpp)
sparsecap_add_test(test_bvh SOURCES test_bvh.cpp LIBS sparsecap_bvh)
sparsecap_add_test(test_shared_mocap SOURCES test_shared_mocap.cpp LIBS sparsecap_bvh NEEDS_SHARED)

# Motion database blob (docs/blob-format.md).
sparsecap_add_test(test_blob_knn SOURCES test_blob_knn.cpp LIBS sparsecap_blob_builder nanoflann::nanoflann)
sparsecap_add_test(test_blob_verify SOURCES test_blob_verify.cpp LIBS sparsecap_blob_builder sparsecap_bake sparsecap::platform)
sparsecap_add_test(test_blob_alloc SOURCES test_blob_alloc.cpp counting_allocator.cpp LIBS sparsecap_blob_builder sparsecap::platform)
sparsecap_add_test(test_blob_golden SOURCES test_blob_golden.cpp LIBS sparsecap_blob_builder)
sparsecap_add_test(test_blob_real SOURCES test_blob_real.cpp LIBS sparsecap_bake nanoflann::nanoflann NEEDS_SHARED)
if(TARGET sparsecap-tool)
  add_test(NAME tool_inspect_golden COMMAND sparsecap-tool inspect ${CMAKE_CURRENT_SOURCE_DIR}/data/golden/blob_v1.bin)
  # Format 1.3: inspect prints the retargeting record (each source's scale and the spread).
  add_test(NAME tool_inspect_golden_1_3 COMMAND sparsecap-tool inspect ${CMAKE_CURRENT_SOURCE_DIR}/data/golden/blob_v1_3.bin)
  set_tests_properties(tool_inspect_golden_1_3 PROPERTIES PASS_REGULAR_EXPRESSION
                       "retargeting: 2 of 3 source clips[^\n]*scales 0.9375..1.0625, bone-length spread up to 25.0 % \\(18.8 % after scaling\\)\n[^\n]*\n  subject-a/walk.bvh +1.0000 +0.0 +0.0  as baked[^\n]*\n  subject-b/walk.bvh +0.9375 +12.5 +3.1  same hierarchy, 1 joint")
  add_test(NAME tool_inspect_rejects_bad_blob COMMAND sparsecap-tool inspect ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/corpus/blob/cyclic_tree)
  set_tests_properties(tool_inspect_rejects_bad_blob PROPERTIES WILL_FAIL TRUE)
endif()

# libFuzzer targets (clang only): -DSPARSECAP_FUZZ=ON. They compile the sources they fuzz
# themselves, instrumented for coverage, ASan and UBSan; ctest replays the committed corpus.
# To fuzz (new inputs go to the first folder, so the committed seeds stay as they are):
#   build/tests/fuzz_bvh_reader -max_total_time=30 -dict=tests/fuzz/bvh.dict $(mktemp -d) tests/fuzz/corpus/bvh
option(SPARSECAP_FUZZ "Build the libFuzzer targets (needs clang)" OFF)
if(SPARSECAP_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "SPARSECAP_FUZZ needs clang with libFuzzer (CXX=clang++; Debian: clang, libclang-rt-dev); "
                        "this build uses ${CMAKE_CXX_COMPILER_ID}.")
  endif()
  set(sparsecap_fuzz_flags -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
  # sparsecap_add_fuzz(<name> CORPUS <folder> [SOURCES <file>...] [INCLUDES <dir>...] [LIBS <target>...])
  # The fuzz target fuzz/<name>.cpp with the given sources compiled in (instrumented), and the
  # ctest test <name>_corpus that replays fuzz/corpus/<folder>.
  function(sparsecap_add_fuzz name)
    cmake_parse_arguments(PARSE_ARGV 1 arg "" "CORPUS" "SOURCES;INCLUDES;LIBS")
    add_executable(${name} fuzz/${name}.cpp ${arg_SOURCES})
    if(arg_INCLUDES)
      target_include_directories(${name} PRIVATE ${arg_INCLUDES})
    endif()
    target_link_libraries(${name} PRIVATE ${arg_LIBS} sparsecap_warnings)
    target_compile_options(${name} PRIVATE ${sparsecap_fuzz_flags})
    target_link_options(${name} PRIVATE ${sparsecap_fuzz_flags})
    add_test(NAME ${name}_corpus COMMAND ${name} -runs=0 ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/corpus/${arg_CORPUS})
  endfunction()
  # The sources of `target` with absolute paths, in `out`.
  function(sparsecap_absolute_sources out target)
    get_target_property(sources ${target} SOURCES)
    get_target_property(dir ${target} SOURCE_DIR)
    list(TRANSFORM sources PREPEND "${dir}/")
    set(${out} ${sources} PARENT_SCOPE)
  endfunction()
  get_target_property(sparsecap_bvh_sources sparsecap_bvh SOURCES)
  sparsecap_add_fuzz(fuzz_bvh_reader CORPUS bvh SOURCES ${sparsecap_bvh_sources}
                     INCLUDES $<TARGET_PROPERTY:sparsecap_bvh,INTERFACE_INCLUDE_DIRECTORIES>
                     LIBS sparsecap::core sparsecap::platform)
  # The ASF/AMC reader (input split at its first zero byte: ASF, then AMC), same sources:
  #   build/tests/fuzz_asfamc_reader -max_total_time=30 -dict=tests/fuzz/asfamc.dict $(mktemp -d) tests/fuzz/corpus/asfamc
  sparsecap_add_fuzz(fuzz_asfamc_reader CORPUS asfamc SOURCES ${sparsecap_bvh_sources}
                     INCLUDES $<TARGET_PROPERTY:sparsecap_bvh,INTERFACE_INCLUDE_DIRECTORIES>
                     LIBS sparsecap::core sparsecap::platform)
  # The blob verifier (and the queries on whatever it accepts), with all of core instrumented:
  #   build/tests/fuzz_blob_verifier -max_total_time=60 $(mktemp -d) tests/fuzz/corpus/blob
  sparsecap_absolute_sources(sparsecap_core_sources sparsecap_core)
  sparsecap_add_fuzz(fuzz_blob_verifier CORPUS blob SOURCES ${sparsecap_core_sources}
                     INCLUDES ${CMAKE_CURRENT_SOURCE_DIR} $<TARGET_PROPERTY:sparsecap_core,INTERFACE_INCLUDE_DIRECTORIES>
                     LIBS Eigen3::Eigen)
  # The IS-900 serial parser, with hal and core instrumented:
  #   build/tests/fuzz_is900_parser -max_total_time=60 -dict=tests/fuzz/is900.dict $(mktemp -d) tests/fuzz/corpus/is900
  sparsecap_absolute_sources(sparsecap_hal_sources sparsecap_hal)
  sparsecap_add_fuzz(fuzz_is900_parser CORPUS is900 SOURCES ${sparsecap_hal_sources} ${sparsecap_core_sources}
                     INCLUDES ${CMAKE_CURRENT_SOURCE_DIR}
                              $<TARGET_PROPERTY:sparsecap_hal,INTERFACE_INCLUDE_DIRECTORIES>
                              $<TARGET_PROPERTY:sparsecap_core,INTERFACE_INCLUDE_DIRECTORIES>
                     LIBS Eigen3::Eigen)
  # The IS-900 emulator's fault list, saved-configuration and host command parsers, with the emulator, hal and core:
  #   build/tests/fuzz_emulator_commands -max_total_time=60 -dict=tests/fuzz/emulator.dict $(mktemp -d) tests/fuzz/corpus/emulator
  sparsecap_add_fuzz(fuzz_emulator_commands CORPUS emulator
                     SOURCES ${PROJECT_SOURCE_DIR}/tools/is900_emulator/src/is900_emulator.cpp
                             ${PROJECT_SOURCE_DIR}/tools/is900_emulator/src/faults.cpp
                             ${PROJECT_SOURCE_DIR}/tools/is900_emulator/src/box_config.cpp
                             ${PROJECT_SOURCE_DIR}/tools/sim/src/random.cpp ${sparsecap_hal_sources}
                             ${sparsecap_core_sources}
                     INCLUDES ${PROJECT_SOURCE_DIR}/tools/is900_emulator/include ${PROJECT_SOURCE_DIR}/tools/sim/include
                              $<TARGET_PROPERTY:sparsecap_hal,INTERFACE_INCLUDE_DIRECTORIES>
                              $<TARGET_PROPERTY:sparsecap_core,INTERFACE_INCLUDE_DIRECTORIES>
                     LIBS Eigen3::Eigen)
  #   build/tests/fuzz_recording_reader -max_total_time=60 $(mktemp -d) tests/fuzz/corpus/recording
  # The tracker recording reader (CSV) of `sparsecap replay`, and the conversion to frames.
  sparsecap_add_fuzz(fuzz_recording_reader CORPUS recording SOURCES ${PROJECT_SOURCE_DIR}/platform/replay/src/recording.cpp
                     INCLUDES ${PROJECT_SOURCE_DIR}/platform/replay/include LIBS sparsecap::core sparsecap::platform)
  #   build/tests/fuzz_toml_config -max_total_time=60 $(mktemp -d) tests/fuzz/corpus/toml
  # The show config (TOML) of `sparsecap run`.
  sparsecap_add_fuzz(fuzz_toml_config CORPUS toml SOURCES ${PROJECT_SOURCE_DIR}/platform/live/src/run_config.cpp
                     INCLUDES ${PROJECT_SOURCE_DIR}/platform/live/include
                     LIBS sparsecap::core sparsecap::platform tomlplusplus::tomlplusplus)
  set(sparsecap_fuzz_console "")
  if(SPARSECAP_CONSOLE)
    #   build/tests/fuzz_console_http -max_total_time=60 -dict=tests/fuzz/http.dict $(mktemp -d) tests/fuzz/corpus/console
    # The console's HTTP requests, with the console's sources instrumented.
    sparsecap_absolute_sources(sparsecap_console_sources sparsecap_console)
    sparsecap_add_fuzz(fuzz_console_http CORPUS console SOURCES ${sparsecap_console_sources}
                       INCLUDES $<TARGET_PROPERTY:sparsecap_console,INTERFACE_INCLUDE_DIRECTORIES>
                       LIBS sparsecap::live sparsecap_console_web sparsecap_httplib)
    set(sparsecap_fuzz_console fuzz_console_http)
  endif()
  # Everything the fuzz step of scripts/test.sh builds.
  add_custom_target(sparsecap_fuzz_targets DEPENDS fuzz_bvh_reader fuzz_asfamc_reader fuzz_blob_verifier fuzz_is900_parser
                                                   fuzz_recording_reader fuzz_toml_config fuzz_emulator_commands
                                                   ${sparsecap_fuzz_console})
endif()
sparsecap_add_test(test_bake SOURCES test_bake.cpp LIBS sparsecap_bake NEEDS_SHARED)
sparsecap_add_test(test_ik_filter SOURCES test_ik_filter.cpp counting_allocator.cpp LIBS sparsecap_sim)
sparsecap_add_test(test_local_regression SOURCES test_local_regression.cpp counting_allocator.cpp)
# The tools' JSON outputs (eval --json, the frame bench): valid JSON, NaN as null.
sparsecap_add_test(test_json_output SOURCES test_json_output.cpp LIBS sparsecap_frame_bench sparsecap_tool_json)
sparsecap_add_test(test_reconstruction SOURCES test_reconstruction.cpp LIBS sparsecap_eval sparsecap_bake NEEDS_SHARED)
sparsecap_add_test(test_recording_csv SOURCES test_recording_csv.cpp LIBS sparsecap_sim)
sparsecap_add_test(test_calibration SOURCES test_calibration.cpp LIBS sparsecap_sim sparsecap_bake sparsecap_eval NEEDS_SHARED)
sparsecap_add_test(test_hold_detection SOURCES test_hold_detection.cpp LIBS sparsecap_sim sparsecap_bake sparsecap_eval NEEDS_SHARED)
sparsecap_add_test(test_calibration_alloc SOURCES test_calibration_alloc.cpp counting_allocator.cpp LIBS sparsecap_sim)
sparsecap_add_test(test_frame_loop_alloc SOURCES test_frame_loop_alloc.cpp counting_allocator.cpp LIBS sparsecap_eval sparsecap_bake NEEDS_SHARED)
# The synthetic variants: the same properties on a database baked from the synthesizer's clips
# (synthetic_mocap_support.h), so core keeps them on a machine without ../shared.
sparsecap_add_test(test_frame_loop_alloc_synthetic SOURCES test_frame_loop_alloc_synthetic.cpp counting_allocator.cpp
                   LIBS sparsecap_eval sparsecap_bake sparsecap_sim)
sparsecap_add_test(test_reconstruction_synthetic SOURCES test_reconstruction_synthetic.cpp LIBS sparsecap_eval sparsecap_bake sparsecap_sim)
sparsecap_add_test(test_is900_protocol SOURCES test_is900_protocol.cpp LIBS sparsecap::hal)
# IS-900 emulator (docs/is900-emulator.md): the state machine, and the real pty link. The pty
# test runs the emulator loop in a thread, which qemu-user (the cross emulator) cannot start
# here; the emulator is a host tool, so that test runs in the host builds only.
sparsecap_add_test(test_is900_emulator SOURCES test_is900_emulator.cpp LIBS sparsecap_is900_emulator sparsecap_bake NEEDS_SHARED)
if(NOT CMAKE_CROSSCOMPILING)
  sparsecap_add_test(test_is900_emulator_pty SOURCES test_is900_emulator_pty.cpp LIBS sparsecap_is900_emulator sparsecap::hal_is900 NEEDS_SHARED)
endif()
# The hardware layer (docs/hal.md): bring-up, watchdog, reconnect, capture replay, backends; the
# box is the IS-900 emulator.
sparsecap_add_test(test_hal_sources SOURCES test_hal_sources.cpp
                   LIBS sparsecap::hal sparsecap::hal_is900 sparsecap::hal_replay sparsecap::hal_fake sparsecap_is900_emulator)
if(CMAKE_CROSSCOMPILING)
  # qemu-user (the cross emulator) cannot start threads here: the pty test runs single-threaded.
  target_compile_definitions(test_hal_sources PRIVATE SPARSECAP_TEST_NO_THREADS=1)
endif()
# The capture daemon end to end (docs/run.md): emulator on a pty -> `sparsecap run` -> VMC to a
# liblo server in the test, and the BVH take. Child processes and ptys: host builds only.
if(NOT CMAKE_CROSSCOMPILING)
  sparsecap_add_program_suite(test_run_daemon LIBS sparsecap_bake NEEDS_SHARED)
  # One ctest test per case, so that ctest -j runs them side by side.
  foreach(case accuracy timing arms_down faults kill ulimit lost)
    if(case STREQUAL accuracy)
      set(filter "emulator -> sparsecap run*")
    elseif(case STREQUAL timing)
      set(filter "a take lasts as long as the stream*")
    elseif(case STREQUAL arms_down)
      set(filter "an arms-down hold before the T-pose*")
    elseif(case STREQUAL faults)
      set(filter "an emulator reboot*")
    elseif(case STREQUAL ulimit)
      set(filter "ulimit -f 100*")
    elseif(case STREQUAL lost)
      set(filter "a sensor lost before the T-pose*")
    else()
      set(filter "kill -9*")
    endif()
    add_test(NAME test_run_daemon_${case} COMMAND test_run_daemon "--test-case=${filter}")
    set_tests_properties(test_run_daemon_${case} PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 120)
  endforeach()
  # Both programs on bad input files and paths (no shared data needed: the golden blob).
  sparsecap_add_program_suite(test_program_inputs)
  add_test(NAME test_program_inputs COMMAND test_program_inputs)
  set_tests_properties(test_program_inputs PROPERTIES TIMEOUT 120)
endif()
# The daemon's streaming path allocates nothing: parser, driver read loop, VMC send, BVH write.
sparsecap_add_test(test_live_alloc SOURCES test_live_alloc.cpp counting_allocator.cpp
                   LIBS sparsecap::hal sparsecap::hal_is900 sparsecap::live)
sparsecap_add_test(test_run_config SOURCES test_run_config.cpp LIBS sparsecap::live)
sparsecap_add_test(test_bvh_recorder SOURCES test_bvh_recorder.cpp LIBS sparsecap::live)
# The one BVH writer: whole file = streamed = the live recorder's take, bytes compared.
sparsecap_add_test(test_bvh_writer SOURCES test_bvh_writer.cpp LIBS sparsecap::live sparsecap_bvh)
if(CMAKE_CROSSCOMPILING)
  # qemu-user cannot start threads here: the recorder's background-sync mode runs on the host only.
  target_compile_definitions(test_bvh_writer PRIVATE SPARSECAP_TEST_NO_THREADS=1)
endif()
# VMC as receivers apply it (EVMC4U: local rotations onto a +Z-facing T-pose humanoid).
sparsecap_add_test(test_vmc_receiver SOURCES test_vmc_receiver.cpp LIBS sparsecap::live sparsecap_bvh NEEDS_SHARED)
# Special and oversized input files, impossible samples, replay's step timing, and the recorder
# on a full disk and at the file size limit (a tmpfs when run as root).
sparsecap_add_test(test_file_faults SOURCES test_file_faults.cpp LIBS sparsecap_bvh sparsecap::replay sparsecap::live)
# Calibration requests (the VMC control port, keys) and take names of the daemon.
sparsecap_add_test(test_live_control SOURCES test_live_control.cpp LIBS sparsecap::live)
# Calibration on demand in the daemon, end to end (docs/run.md): SIGUSR1, the VMC control
# request and the 'c' key recalibrate mid-run; a request that finds no hold keeps the old one; every conformance recording (../shared/recordings) calibrates
# live through `sim-is900 --recording`. Host builds only (child processes and ptys).
if(NOT CMAKE_CROSSCOMPILING)
  sparsecap_add_program_suite(test_run_recalibration LIBS sparsecap_bake NEEDS_SHARED)
  add_test(NAME test_run_recalibration_triggers COMMAND test_run_recalibration "--test-case=SIGUSR1 then*")
  add_test(NAME test_run_recalibration_failed COMMAND test_run_recalibration "--test-case=a request that finds no hold*")
  add_test(NAME test_run_recalibration_recordings COMMAND test_run_recalibration "--test-case=every conformance recording*")
  set_tests_properties(test_run_recalibration_triggers test_run_recalibration_failed test_run_recalibration_recordings
                       PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 120)
endif()
# `sim-is900 --recording`: a recording decodes through the hal to its own values.
sparsecap_add_test(test_is900_recording_playback SOURCES test_is900_recording_playback.cpp LIBS sparsecap_is900_emulator)
# The daemon's calibration on demand on a synthetic humanoid, allocation-free.
sparsecap_add_test(test_live_calibration SOURCES test_live_calibration.cpp counting_allocator.cpp LIBS sparsecap::live sparsecap_sim)
sparsecap_add_test(test_retarget SOURCES test_retarget.cpp LIBS sparsecap_bake NEEDS_SHARED)

# The operator's console in a real browser: Debian's chromium driven by playwright-core
# (tests/browser, installed with `npm ci` there), against sparsecap run fed by sim-is900.
# Skips (77) with a message when node, chromium or the npm packages are missing.
if(SPARSECAP_CONSOLE AND TARGET sparsecap-tool)
  # The frame loop's publication under clients (one stalled); the snapshot buffer; the rules.
  sparsecap_add_test(test_console_server SOURCES test_console_server.cpp counting_allocator.cpp
                     LIBS sparsecap::console sparsecap_sim)
  # Hostile HTTP against the running daemon (child processes, a pty).
  sparsecap_add_program_suite(test_console_http)
  add_test(NAME test_console_http COMMAND test_console_http)
  set_tests_properties(test_console_http PROPERTIES TIMEOUT 180)
  add_test(NAME browser_console
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/browser/run.sh $<TARGET_FILE:sparsecap> $<TARGET_FILE:sparsecap-tool>
                   ${CMAKE_BINARY_DIR}/browser)
  set_tests_properties(browser_console PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300)
endif()
