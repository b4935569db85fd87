# tools: host-side programs and the code only they need (file importers, bakers).
# Dependencies point one way: tools -> core, never core -> tools.

add_subdirectory(bvh)
add_subdirectory(blob)
add_subdirectory(bench)
add_subdirectory(bake)
add_subdirectory(eval)
add_subdirectory(sim)

add_executable(sparsecap-tool
  cli/main.cpp
  cli/cmd_bvh_info.cpp
  cli/cmd_bake.cpp
  cli/cmd_eval.cpp
)
target_link_libraries(sparsecap-tool PRIVATE sparsecap_bvh sparsecap_bake sparsecap_eval CLI11::CLI11 sparsecap_warnings)
# sparsecap-tool inspect (motion database blobs).
target_sources(sparsecap-tool PRIVATE cli/cmd_inspect.cpp)
target_link_libraries(sparsecap-tool PRIVATE sparsecap::platform)
