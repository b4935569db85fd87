# The accuracy benchmark: simulated trackers, calibration (platform/replay's session), every
# method, metrics.
add_library(sparsecap_eval STATIC evaluate.cpp metrics.cpp recordings.cpp report.cpp html_report.cpp)
target_include_directories(sparsecap_eval PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(sparsecap_eval PUBLIC sparsecap_bvh sparsecap_sim sparsecap_bake sparsecap::replay sparsecap::core PRIVATE sparsecap_tool_json sparsecap_console_web sparsecap_warnings)
