# The accuracy benchmark: simulated trackers, calibration (platform/replay's session), every
# method, metrics. One file per job: the sensor setups, the takes (ground truth, perfect
# sensors), the simulated and calibrated takes, the evaluation loop, the metrics, the
# conformance recordings and the report.
add_library(sparsecap_eval STATIC
  src/sensor_setup.cpp
  src/eval_take.cpp
  src/simulated_take.cpp
  src/evaluate.cpp
  src/metrics.cpp
  src/recordings.cpp
  src/report.cpp
  src/html_report.cpp
)
target_include_directories(sparsecap_eval PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(sparsecap_eval PUBLIC sparsecap_bvh sparsecap_sim sparsecap_bake sparsecap::replay sparsecap::core PRIVATE sparsecap_tool_json sparsecap_console_web sparsecap_warnings)
