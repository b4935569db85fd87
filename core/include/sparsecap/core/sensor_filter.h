// Per-sensor input filtering: a constant-velocity Kalman filter on each calibrated sensor's
// position and orientation, run before features and IK so the limbs are not pinned to raw
// tracker noise (docs/method.md leaves the pipeline's input unfiltered; this is the product's
// addition, measured in docs/results.md).
//
// Model, per axis of position and of the orientation's rotation vector: state (value,
// velocity), white acceleration of spectral density q driving it, a measurement of the value
// with variance r. A constant velocity is tracked without lag; lag appears only while the
// sensor accelerates, and shrinks as q grows. Orientation is filtered multiplicatively: the
// innovation is log(z * q_hat^-1) in the model frame, so quaternion signs never matter.
//
// The alternative kind, kOneEuro, is the One-Euro filter (Casiez, Roussel & Vogel, CHI 2012): a
// first-order low-pass whose cutoff rises with the filtered speed, min_cutoff_hz + beta x speed,
// applied to position and (multiplicatively, as above) to orientation.
//
// Allocation-free, never throws.
#pragma once

#include <cstdint>

#include "sparsecap/core/math.h"
#include "sparsecap/core/result.h"
#include "sparsecap/core/sensor_features.h"

namespace sparsecap {

enum class SensorFilterKind : std::uint8_t {
  kKalman = 0,   ///< constant-velocity Kalman filter (the default)
  kOneEuro = 1,  ///< One-Euro filter
};

/// "kalman" or "one-euro"; never null.
const char* sensor_filter_kind_name(SensorFilterKind kind);

struct SensorFilterOptions {
  SensorFilterKind kind = SensorFilterKind::kKalman;
  /// Measurement noise, RMS per axis: metres of position, radians of rotation. Defaults: the
  /// IS-900 class of shared/docs/evaluation.md (3 mm and 0.5 degrees RMS in 3-D).
  float position_noise_m = 0.0017f;
  float rotation_noise_rad = 0.005f;
  /// Process noise: spectral density of the white acceleration per axis, m^2/s^3 and
  /// rad^2/s^3. Larger follows faster motion with less lag and removes less noise. Defaults
  /// chosen on database clips (not the test clips): +0.06 to +0.08 frames of lag at 60 Hz
  /// (docs/results.md).
  float position_process = 0.5f;
  float rotation_process = 5.0f;
  /// A gap between two updates longer than this restarts the filter from the new sample.
  float restart_gap_s = 0.25f;
  /// kOneEuro: cutoff at rest (Hz) and its growth per unit of speed (per m/s for position, per
  /// rad/s for orientation), and the cutoff of the speed estimate itself (Hz). Defaults chosen
  /// on the validation clips (docs/results.md); at equal jitter it lags more than the Kalman
  /// filter there, which is why kKalman is the default.
  float position_min_cutoff_hz = 4.0f;
  float position_beta = 40.0f;
  float rotation_min_cutoff_hz = 4.0f;
  float rotation_beta = 5.0f;
  float derivative_cutoff_hz = 1.0f;

  /// True when the kind is known and every other field is positive and finite (the betas may be 0).
  bool validate() const;
};

/// One sensor's filter. Call update() with each tracked sample, in time order.
class SensorFilter {
 public:
  SensorFilter() = default;
  explicit SensorFilter(const SensorFilterOptions& options) : options_(options) {}

  /// Forgets the state: the next update() starts over from its sample.
  void reset() { started_ = false; }
  /// Folds in a measurement taken at time_s and writes the filtered estimate at that time to
  /// *out. The first sample, one after a gap longer than restart_gap_s, or one earlier than the
  /// previous restarts the filter (the output is the sample). invalid_argument for a null out,
  /// invalid options or a non-finite sample or time; ok otherwise.
  Result update(double time_s, const SensorSample& measurement, SensorSample* out);

 private:
  struct Covariance {
    float p00 = 0, p01 = 0, p11 = 0;
  };
  // Predicts a (value, velocity) covariance across dt with process noise q, then returns the
  // gains of a measurement with variance r and updates the covariance.
  static void predict_and_gain(Covariance& p, float dt, float q, float r, float* k0, float* k1);
  // The Kalman (or One-Euro) step from the state to the measurement z, dt after the state.
  void kalman_step(float dt, const SensorSample& measurement, const Quat& z);
  void one_euro_step(float dt, const SensorSample& measurement, const Quat& z);

  SensorFilterOptions options_{};
  bool started_ = false;
  double time_s_ = 0.0;
  Vec3 position_ = Vec3::Zero(), velocity_ = Vec3::Zero();
  Quat orientation_ = Quat::Identity();
  Vec3 angular_velocity_ = Vec3::Zero();
  Covariance position_cov_{}, rotation_cov_{};
};

}  // namespace sparsecap
