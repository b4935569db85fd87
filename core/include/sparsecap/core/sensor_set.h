// Which joints carry trackers, and the weights of the query metric (paper eq. 2).
#pragma once

#include <array>
#include <cstdint>
#include <string_view>

#include "sparsecap/core/limits.h"
#include "sparsecap/core/math.h"
#include "sparsecap/core/skeleton.h"

namespace sparsecap {

/// Longest sensor name ("pelvis", "lhand", ...), without the terminating zero.
inline constexpr int kMaxSensorNameLength = 15;

/// The six terms of the query metric, in the paper's order (c_p, c_q, c_v, c_w, c_d, c_e).
enum class FeatureTerm : std::uint8_t {
  kPosition = 0,
  kOrientation = 1,
  kVelocity = 2,
  kAngularVelocity = 3,
  kAcceleration = 4,
  kAngularAcceleration = 5,
};
inline constexpr int kFeatureTermCount = 6;

/// Numbers one sensor contributes to a term: 3, except orientation (6: the first two columns
/// of the rotation matrix, continuous and independent of the quaternion's sign).
constexpr int feature_term_width(FeatureTerm term) { return term == FeatureTerm::kOrientation ? 6 : 3; }

/// Weights of the metric; a term with weight 0 is left out of the feature vector entirely.
/// Defaults are the paper's sensor-setup study: c_p = 0.6, c_q = 0.2, c_v = 0.2.
struct MetricWeights {
  std::array<float, kFeatureTermCount> c{0.6f, 0.2f, 0.2f, 0.0f, 0.0f, 0.0f};
  float operator[](FeatureTerm t) const { return c[static_cast<std::size_t>(t)]; }
};

/// One tracker: a name and the skeleton joint it is strapped to.
struct SensorSlot {
  std::array<char, kMaxSensorNameLength + 1> name{};
  JointIndex joint = kNoJoint;
  std::string_view name_view() const { return name.data(); }
};

/// The trackers of a database, at most kMaxSensors. Sensor 0 is the pelvis (root) tracker,
/// which defines the heading frame.
struct SensorSet {
  int count = 0;
  std::array<SensorSlot, kMaxSensors> sensors{};
  MetricWeights weights{};
  /// The pelvis joint's forward (facing) direction in the pelvis joint's own frame.
  Vec3 pelvis_forward_local = Vec3::UnitZ();

  /// Appends a sensor. Fails with capacity_exceeded past kMaxSensors or for a name longer than
  /// kMaxSensorNameLength, invalid_argument for an empty or duplicate name or a joint < 0.
  Result add(std::string_view name, JointIndex joint);
  /// Index of the sensor with this name, or -1.
  int find(std::string_view name) const;
  /// Length of the feature vector this set produces with its weights.
  int feature_dimension() const;
};

}  // namespace sparsecap
