// Raw tracker readings in the tracker's reference frame, before calibration, and the fixed
// axis change between the IS-900 reference frame and the model frame (docs/conventions.md,
// "Calibration and the tracker frame").
#pragma once

#include <array>

#include "sparsecap/core/limits.h"
#include "sparsecap/core/math.h"

namespace sparsecap {

/// One reading of one tracker in the tracker's reference frame. IS-900 convention:
/// right-handed, X forward, Y right, Z down, metres. orientation maps sensor-frame vectors into
/// the reference frame (it is T_tracker_sensor's rotation). When tracked is false the values
/// are whatever the source held (typically the last good reading) and must not be used.
struct TrackerSample {
  Vec3 position = Vec3::Zero();
  Quat orientation = Quat::Identity();
  bool tracked = false;
};

/// One time step: a reading of every sensor of a set, in set order (sensor 0 the pelvis).
struct TrackerFrame {
  double time_s = 0.0;
  int sensor_count = 0;
  std::array<TrackerSample, kMaxSensors> samples{};
};

/// The fixed rotation from model axes (Y up, a T-posed character faces +Z with its left hand
/// at +X) to IS-900 axes: tracker X = model +Z (forward), tracker Y = model -X (right),
/// tracker Z = model -Y (down). v_tracker = is900_from_model_axes() * v_model. As a matrix its
/// rows are (0 0 1), (-1 0 0), (0 -1 0); as a quaternion (w, x, y, z) = (0.5, -0.5, 0.5, -0.5).
inline Quat is900_from_model_axes() { return Quat(0.5f, -0.5f, 0.5f, -0.5f); }

}  // namespace sparsecap
