// Shared by the calibration suites: a small synthetic humanoid whose rest pose is a T-pose,
// the comparisons the suites make, and the T-pose feed loop.
#pragma once

#include <doctest/doctest.h>

#include <vector>

#include "sparsecap/core/calibration.h"
#include "sparsecap/core/forward_kinematics.h"
#include "sparsecap/core/sensor_set.h"
#include "sparsecap/core/skeleton.h"
#include "sparsecap/core/tpose_detector.h"
#include "sparsecap/sim/humanoid.h"
#include "sparsecap/sim/recording.h"
#include "sparsecap/sim/sensor_simulator.h"

namespace sparsecap::test {

/// The project's humanoid (sim::synth_humanoid: 19 joints, facing +Z, left hand towards +X,
/// 1.75 m tall, feet on the floor in its rest pose, which is a T-pose) and the five-sensor set
/// of the presets.
inline void make_humanoid(Skeleton& skeleton, SensorSet& set) {
  REQUIRE_NOTHROW(skeleton = sim::synth_humanoid());
  REQUIRE_NOTHROW(set = sim::humanoid_sensor_set(skeleton));
}

inline float degrees_between(const Quat& a, const Quat& b) { return radians_to_degrees(rotation_angle_between(a, b)); }

/// How far a calibration's offsets are from the simulator's, worst sensor: centimetres and degrees.
struct OffsetError {
  float cm = 0.0f;
  float deg = 0.0f;
};

inline OffsetError offset_error(const Calibration& c, const sim::SimulationTruth& truth) {
  OffsetError e;
  for (int i = 0; i < c.sensor_count; ++i) {
    const Transform expected = truth.joint_from_sensor[static_cast<std::size_t>(i)].inverse();
    const Transform& found = c.sensor_from_joint[static_cast<std::size_t>(i)];
    e.cm = std::max(e.cm, 100.0f * (found.translation - expected.translation).norm());
    e.deg = std::max(e.deg, degrees_between(found.rotation, expected.rotation));
  }
  return e;
}

/// Joint error of calibrated readings against the ground truth over steps [first, end): the
/// truth T_model_joint goes through the known T_tracker_model, then through the calibration's
/// own T_model_tracker and 1 / s, i.e. into the frame the calibrated readings are in. Returns
/// the worst and the mean position error (cm) and the worst rotation error (degrees).
struct JointError {
  float max_cm = 0.0f;
  float mean_cm = 0.0f;
  float max_deg = 0.0f;
};

inline JointError joint_error(const Calibration& c, const sim::Simulation& sim, const std::vector<TrackerFrame>& frames,
                              std::size_t first) {
  JointError e;
  double sum = 0.0;
  long count = 0;
  for (std::size_t k = first; k < frames.size(); ++k) {
    for (int i = 0; i < c.sensor_count; ++i) {
      const auto s = static_cast<std::size_t>(i);
      if (!frames[k].samples[s].tracked) continue;
      const SensorSample found = c.apply(i, frames[k].samples[s]);
      const Transform truth = c.model_from_tracker * sim.truth.tracker_from_model * sim.truth.sensor_joints[k][s];
      const float cm = 100.0f * (found.position - truth.translation / c.scale).norm();
      e.max_cm = std::max(e.max_cm, cm);
      e.max_deg = std::max(e.max_deg, degrees_between(found.orientation, truth.rotation));
      sum += cm;
      ++count;
    }
  }
  e.mean_cm = count > 0 ? static_cast<float>(sum / static_cast<double>(count)) : 0.0f;
  return e;
}

/// Feeds frames to the detector until it calibrates; the index of the step that completed the
/// calibration, or -1.
inline int feed_until_calibrated(TPoseDetector& detector, const std::vector<TrackerFrame>& frames) {
  for (std::size_t k = 0; k < frames.size(); ++k) {
    const auto n = static_cast<std::size_t>(frames[k].sensor_count);
    REQUIRE(detector.feed(frames[k].time_s, std::span<const TrackerSample>(frames[k].samples.data(), n)) == Result::ok);
    if (detector.state() == TPoseState::kCalibrated) return static_cast<int>(k);
  }
  return -1;
}

}  // namespace sparsecap::test
