// The query features of paper eq. 2: each sensor's position, orientation and their time
// derivatives, expressed in the heading frame (docs/conventions.md), in SI units.
//
// Layout of a feature vector: term-major. For each term of FeatureTerm in order whose metric
// weight is > 0, for each sensor of the set in order, feature_term_width(term) numbers:
//   position             p_h = R_hᵀ (p − o)                              (m)
//   orientation          first two columns of R_hᵀ R_sensor, column-major (unitless)
//   velocity             R_hᵀ (p_t − p_{t−1}) / dt                       (m/s)
//   angular velocity     R_hᵀ log(q_t q_{t−1}⁻¹) / dt                    (rad/s, world-frame axis)
//   acceleration         R_hᵀ (p_t − 2 p_{t−1} + p_{t−2}) / dt²          (m/s²)
//   angular acceleration R_hᵀ (ω_t − ω_{t−1}) / dt                       (rad/s²)
// where (R_h, o) is the heading frame of the current pelvis sample. Backward differences only,
// so the same code serves the live, causal pipeline and the database bake.
#pragma once

#include <span>

#include "sparsecap/core/math.h"
#include "sparsecap/core/result.h"
#include "sparsecap/core/sensor_set.h"

namespace sparsecap {

/// A tracker's pose in the model frame, already mapped onto its joint by calibration.
struct SensorSample {
  Vec3 position = Vec3::Zero();
  Quat orientation = Quat::Identity();
};

/// Most numbers one feature vector can hold: every term, every sensor.
inline constexpr int kMaxFeatureDimension = kMaxSensors * (3 + 6 + 3 + 3 + 3 + 3);

/// The heading frame of a pelvis sample: world_from_heading has its origin on the floor (y = 0)
/// under the pelvis and its +Z along the pelvis' horizontal facing direction. When the pelvis
/// faces straight up or down the facing is undefined and the yaw is taken as 0.
Transform world_from_heading(const SensorSample& pelvis, const Vec3& pelvis_forward_local);

/// Rotation vector (axis × angle, radians) of q; the shorter way round for either sign of q.
Vec3 rotation_log(const Quat& q);
/// The rotation of a rotation vector: rotation_exp(rotation_log(q)) is q or −q.
Quat rotation_exp(const Vec3& rotation_vector);

/// Computes one feature vector from three consecutive samples of every sensor of the set.
struct SensorFeatureJob {
  const SensorSet* sensor_set = nullptr;
  /// Samples at t, t − dt and t − 2 dt, one per sensor of the set, sensor 0 the pelvis.
  std::span<const SensorSample> now;
  std::span<const SensorSample> previous;
  std::span<const SensorSample> before_previous;
  float dt_s = 1.0f / 60.0f;
  /// Output, at least sensor_set->feature_dimension() numbers.
  std::span<float> out_features;

  /// True when the set is non-empty, the spans hold one sample per sensor, dt_s > 0 and the
  /// output is large enough.
  bool validate() const;
  /// Fills out_features; invalid_argument when validate() is false.
  Result run() const;
};

}  // namespace sparsecap
