# The board program `sparsecap`, board-side code only: `run` (the daemon, platform/live) and
# `replay` (the recording reader, session calibration and BVH take writer of platform/replay);
# nothing of tools/, so a board build (-DSPARSECAP_BUILD_TOOLS=OFF -DSPARSECAP_BUILD_TESTS=OFF)
# has it too. Built into the top of the build tree (build/release/sparsecap), where the scripts
# and docs/run.md look for it.
add_executable(sparsecap main.cpp cmd_run.cpp)
target_link_libraries(sparsecap PRIVATE sparsecap::platform sparsecap::live sparsecap::replay CLI11::CLI11 sparsecap_warnings)
set_target_properties(sparsecap PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR})
if(SPARSECAP_CONSOLE)
  target_link_libraries(sparsecap PRIVATE sparsecap::console)
  target_compile_definitions(sparsecap PRIVATE SPARSECAP_HAS_CONSOLE=1)
endif()
