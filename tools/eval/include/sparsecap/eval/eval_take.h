// A test clip prepared for the accuracy benchmark: calibrated input frames and the ground truth
// in the same frame; and the ideal take whose sensors report their joints exactly.
#pragma once

#include <cstddef>
#include <string>
#include <vector>

#include "sparsecap/core/reconstructor.h"
#include "sparsecap/core/sensor_set.h"
#include "sparsecap/core/skeleton.h"
#include "sparsecap/eval/metrics.h"

namespace sparsecap::eval {

/// One test clip prepared for reconstruction: calibrated input frames (model frame, database
/// size) and the ground truth in the same frame, one entry per time step.
struct EvalTake {
  std::string name;
  std::string set_name;  ///< "A", "B", or the manifest glob it came from
  double rate_hz = 60.0;
  std::vector<SensorFrame> frames;
  std::vector<FrameJoints> truth;
  /// Steps before this one are the holds and blends before the motion (the arms-down hold, when
  /// simulated, and the T-pose hold): reconstructed, not scored.
  std::size_t first_scored = 0;
};

/// Ground truth joints of a pose (world positions by FK, local rotations).
FrameJoints frame_joints(const Skeleton& skeleton, const Pose& pose);

/// A take whose sensors report their joints exactly (no mounting offsets, noise or
/// calibration): the ceiling of what the methods can do, and a check of the pipeline itself.
EvalTake perfect_sensor_take(const Skeleton& skeleton, const SensorSet& set, const std::vector<Pose>& poses,
                             double rate_hz, std::string name, std::string set_name);

}  // namespace sparsecap::eval
