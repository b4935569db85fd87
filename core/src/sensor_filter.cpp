#include "sparsecap/core/sensor_filter.h"

#include <cmath>

namespace sparsecap {
namespace {

bool positive_finite(float v) { return std::isfinite(v) && v > 0.0f; }
bool finite(const Vec3& v) { return v.allFinite(); }

// Velocity variance at a (re)start: the velocity is unknown, so the first updates learn it.
constexpr float kInitialSpeedVariance = 4.0f;  // (2 m/s)^2 and (2 rad/s)^2

}  // namespace

bool SensorFilterOptions::validate() const {
  const auto non_negative_finite = [](float v) { return std::isfinite(v) && v >= 0.0f; };
  return (kind == SensorFilterKind::kKalman || kind == SensorFilterKind::kOneEuro) &&
         positive_finite(position_noise_m) && positive_finite(rotation_noise_rad) &&
         positive_finite(position_process) && positive_finite(rotation_process) && positive_finite(restart_gap_s) &&
         positive_finite(position_min_cutoff_hz) && positive_finite(rotation_min_cutoff_hz) &&
         positive_finite(derivative_cutoff_hz) && non_negative_finite(position_beta) &&
         non_negative_finite(rotation_beta);
}

const char* sensor_filter_kind_name(SensorFilterKind kind) {
  return kind == SensorFilterKind::kOneEuro ? "one-euro" : "kalman";
}

void SensorFilter::predict_and_gain(Covariance& p, float dt, float q, float r, float* k0, float* k1) {
  // P = F P F^T + Q with F = [1 dt; 0 1], Q = q [dt^3/3 dt^2/2; dt^2/2 dt].
  const float p00 = p.p00 + dt * (2.0f * p.p01 + dt * p.p11) + q * dt * dt * dt / 3.0f;
  const float p01 = p.p01 + dt * p.p11 + q * dt * dt / 2.0f;
  const float p11 = p.p11 + q * dt;
  const float s = p00 + r;
  *k0 = p00 / s;
  *k1 = p01 / s;
  p.p00 = (1.0f - *k0) * p00;
  p.p01 = (1.0f - *k0) * p01;
  p.p11 = p11 - *k1 * p01;
}

void SensorFilter::kalman_step(float dt, const SensorSample& measurement, const Quat& z) {
  float k0 = 0.0f, k1 = 0.0f;
  predict_and_gain(position_cov_, dt, options_.position_process, options_.position_noise_m * options_.position_noise_m,
                   &k0, &k1);
  const Vec3 predicted_position = position_ + velocity_ * dt;
  const Vec3 position_innovation = measurement.position - predicted_position;
  position_ = predicted_position + k0 * position_innovation;
  velocity_ += k1 * position_innovation;

  predict_and_gain(rotation_cov_, dt, options_.rotation_process,
                   options_.rotation_noise_rad * options_.rotation_noise_rad, &k0, &k1);
  const Quat predicted_orientation = (rotation_exp(angular_velocity_ * dt) * orientation_).normalized();
  // rotation_log takes the short way, so the sign of z does not matter.
  const Vec3 rotation_innovation = rotation_log(z * predicted_orientation.conjugate());
  orientation_ = (rotation_exp(k0 * rotation_innovation) * predicted_orientation).normalized();
  angular_velocity_ += k1 * rotation_innovation;
}

void SensorFilter::one_euro_step(float dt, const SensorSample& measurement, const Quat& z) {
  if (!(dt > 0.0f)) return;  // two samples at one instant: keep the estimate
  // Smoothing factor of a first-order low-pass at this cutoff and step.
  const auto smoothing = [dt](float cutoff_hz) {
    const float tau = 1.0f / (2.0f * 3.14159265f * cutoff_hz);
    return 1.0f / (1.0f + tau / dt);
  };
  const float ad = smoothing(options_.derivative_cutoff_hz);
  // velocity_ and angular_velocity_ hold the low-passed speeds.
  const Vec3 step = measurement.position - position_;
  velocity_ += ad * (step / dt - velocity_);
  position_ += smoothing(options_.position_min_cutoff_hz + options_.position_beta * velocity_.norm()) * step;

  const Vec3 turn = rotation_log(z * orientation_.conjugate());
  angular_velocity_ += ad * (turn / dt - angular_velocity_);
  const float ar = smoothing(options_.rotation_min_cutoff_hz + options_.rotation_beta * angular_velocity_.norm());
  orientation_ = (rotation_exp(ar * turn) * orientation_).normalized();
}

Result SensorFilter::update(double time_s, const SensorSample& measurement, SensorSample* out) {
  if (out == nullptr || !options_.validate() || !std::isfinite(time_s) || !finite(measurement.position) ||
      !measurement.orientation.coeffs().allFinite() || !(measurement.orientation.norm() > 0.0f)) {
    return Result::invalid_argument;
  }
  const Quat z = measurement.orientation.normalized();
  const double gap = time_s - time_s_;
  if (!started_ || !(gap >= 0.0) || gap > options_.restart_gap_s) {
    started_ = true;
    time_s_ = time_s;
    position_ = measurement.position;
    velocity_ = Vec3::Zero();
    orientation_ = z;
    angular_velocity_ = Vec3::Zero();
    const float rp = options_.position_noise_m * options_.position_noise_m;
    const float rr = options_.rotation_noise_rad * options_.rotation_noise_rad;
    position_cov_ = {rp, 0.0f, kInitialSpeedVariance};
    rotation_cov_ = {rr, 0.0f, kInitialSpeedVariance};
    *out = {position_, orientation_};
    return Result::ok;
  }
  const auto dt = static_cast<float>(gap);
  time_s_ = time_s;
  if (options_.kind == SensorFilterKind::kOneEuro) {
    one_euro_step(dt, measurement, z);
  } else {
    kalman_step(dt, measurement, z);
  }
  // Keep the output in the measurement's hemisphere, as the unfiltered pipeline would see it.
  if (orientation_.dot(z) < 0.0f) orientation_.coeffs() = -orientation_.coeffs();

  *out = {position_, orientation_};
  return Result::ok;
}

}  // namespace sparsecap
