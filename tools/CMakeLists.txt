# tools: host-side programs and the code only they need (file importers, bakers).
# Dependencies point one way: tools -> core, never core -> tools.

add_subdirectory(bvh)
add_subdirectory(json)
add_subdirectory(blob)
add_subdirectory(bench)
add_subdirectory(bake)
add_subdirectory(eval)
add_subdirectory(sim)
add_subdirectory(is900_emulator)
add_subdirectory(take_check)

add_executable(sparsecap-tool
  cli/main.cpp
  cli/cmd_bvh_info.cpp
  cli/cmd_repair_take.cpp
  cli/cmd_bake.cpp
  cli/cmd_eval.cpp
)
target_link_libraries(sparsecap-tool PRIVATE sparsecap_bvh sparsecap_bake sparsecap_eval CLI11::CLI11 sparsecap_warnings)
# sparsecap-tool inspect (motion database blobs).
target_sources(sparsecap-tool PRIVATE cli/cmd_inspect.cpp)
target_link_libraries(sparsecap-tool PRIVATE sparsecap::platform)
# sparsecap-tool sim-is900 (IS-900 tracker emulator on a pty).
target_sources(sparsecap-tool PRIVATE cli/cmd_sim_is900.cpp)
target_link_libraries(sparsecap-tool PRIVATE sparsecap_is900_emulator)
# sparsecap-tool bench (per-stage frame time, tools/bench/frame_bench.h).
target_sources(sparsecap-tool PRIVATE cli/cmd_bench.cpp)
target_link_libraries(sparsecap-tool PRIVATE sparsecap_frame_bench)
target_compile_definitions(sparsecap-tool PRIVATE
  SPARSECAP_DEFAULT_MANIFEST="${SPARSECAP_SHARED_DIR}/mocap/clips.tsv")
# sparsecap-tool take-accuracy (a live take against the clip the trackers played).
target_sources(sparsecap-tool PRIVATE cli/cmd_take_accuracy.cpp)
target_link_libraries(sparsecap-tool PRIVATE sparsecap_take_check)
# sparsecap-tool synth-clip (motion the project makes itself, for the demo without ../shared).
target_sources(sparsecap-tool PRIVATE cli/cmd_synth_clip.cpp)
target_link_libraries(sparsecap-tool PRIVATE sparsecap_sim)
