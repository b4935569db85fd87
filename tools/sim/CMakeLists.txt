# sparsecap_sim: the sensor recording CSV writer (the format and reader are platform/replay's)
# the sensor simulator of docs/evaluation.md and the project's own humanoid and its motion
# (humanoid.h). Host-side (allocates, throws in the
# simulator); depends on core, platform/replay and the BVH tools.
add_library(sparsecap_sim STATIC
  src/recording.cpp
  src/random.cpp
  src/sensor_simulator.cpp
  src/humanoid.cpp
)
target_include_directories(sparsecap_sim PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(sparsecap_sim PUBLIC sparsecap_bvh sparsecap::replay sparsecap::core PRIVATE sparsecap_warnings)
