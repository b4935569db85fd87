// The per-sensor input filter (core/include/sparsecap/core/sensor_filter.h): a constant
// velocity passes without lag, white noise is reduced, quaternion signs do not matter, gaps and
// time going backwards restart it, and bad input is refused.
#include <doctest/doctest.h>

#include <array>
#include <cmath>
#include <random>
#include <string>

#include "sparsecap/core/sensor_filter.h"

using namespace sparsecap;

namespace {

constexpr double kDt = 1.0 / 60.0;

SensorSample moving_sample(double t) {
  SensorSample s;
  s.position = Vec3(0.5f, 1.0f, -0.25f) * static_cast<float>(t) + Vec3(0.1f, 0.9f, 0.0f);
  s.orientation =
      rotation_exp(Vec3(0.3f, -1.2f, 0.7f) * static_cast<float>(t)) * Quat(Eigen::AngleAxisf(0.4f, Vec3::UnitX()));
  return s;
}

}  // namespace

TEST_CASE("sensor filter: constant linear and angular velocity pass without lag") {
  SensorFilter filter;
  SensorSample out;
  float position_error = 0.0f, rotation_error = 0.0f;
  for (int i = 0; i < 240; ++i) {
    const double t = i * kDt;
    const SensorSample z = moving_sample(t);
    REQUIRE(filter.update(t, z, &out) == Result::ok);
    if (i == 0) {
      CHECK(out.position == z.position);
    }
    if (i >= 120) {
      position_error = std::max(position_error, (out.position - z.position).norm());
      rotation_error = std::max(rotation_error, rotation_angle_between(out.orientation, z.orientation));
    }
  }
  MESSAGE("after 2 s at constant velocity: position error " << position_error * 1e3f << " mm, rotation error "
                                                            << radians_to_degrees(rotation_error) << " deg");
  CHECK(position_error < 1e-4f);
  CHECK(rotation_error < degrees_to_radians(0.01f));
}

TEST_CASE("sensor filter: white noise on a still sensor is reduced") {
  std::mt19937 rng(7);
  std::normal_distribution<float> noise(0.0f, 0.002f), angle(0.0f, 0.005f);
  SensorFilter filter;
  SensorSample out;
  const SensorSample truth{Vec3(0.2f, 1.4f, 0.3f), Quat(Eigen::AngleAxisf(1.0f, Vec3(1, 2, 3).normalized()))};
  double in_sq = 0.0, out_sq = 0.0, in_rot_sq = 0.0, out_rot_sq = 0.0, in_jerk_sq = 0.0, out_jerk_sq = 0.0;
  int counted = 0;
  std::array<Vec3, 4> in_history, out_history;
  in_history.fill(Vec3::Zero());
  out_history.fill(Vec3::Zero());
  for (int i = 0; i < 2000; ++i) {
    SensorSample z = truth;
    z.position += Vec3(noise(rng), noise(rng), noise(rng));
    z.orientation = (rotation_exp(Vec3(angle(rng), angle(rng), angle(rng))) * truth.orientation).normalized();
    REQUIRE(filter.update(i * kDt, z, &out) == Result::ok);
    for (int k = 3; k > 0; --k) {
      in_history[static_cast<std::size_t>(k)] = in_history[static_cast<std::size_t>(k - 1)];
      out_history[static_cast<std::size_t>(k)] = out_history[static_cast<std::size_t>(k - 1)];
    }
    in_history[0] = z.position;
    out_history[0] = out.position;
    if (i < 200) continue;
    const auto third = [](const std::array<Vec3, 4>& h) {
      return (h[0] - 3.0f * h[1] + 3.0f * h[2] - h[3]).squaredNorm();
    };
    in_jerk_sq += third(in_history);
    out_jerk_sq += third(out_history);
    in_sq += (z.position - truth.position).squaredNorm();
    out_sq += (out.position - truth.position).squaredNorm();
    in_rot_sq += std::pow(rotation_angle_between(z.orientation, truth.orientation), 2.0f);
    out_rot_sq += std::pow(rotation_angle_between(out.orientation, truth.orientation), 2.0f);
    ++counted;
  }
  const double position_ratio = std::sqrt(out_sq / in_sq), rotation_ratio = std::sqrt(out_rot_sq / in_rot_sq);
  const double jerk_ratio = std::sqrt(out_jerk_sq / in_jerk_sq);
  MESSAGE("RMS out / in over " << counted << " samples: position error " << position_ratio << ", rotation error "
                               << rotation_ratio << ", third difference of position (jitter) " << jerk_ratio);
  // The defaults trade little lag for a large cut in jitter, the high-frequency part of the noise.
  CHECK(position_ratio < 0.9);
  CHECK(rotation_ratio < 0.9);
  CHECK(jerk_ratio < 0.65);  // 0.54 measured with the defaults
}

TEST_CASE("sensor filter: the measurement's sign does not matter and the output keeps it") {
  std::mt19937 rng(3);
  std::bernoulli_distribution flip(0.5);
  SensorFilter plain, flipped;
  SensorSample a, b;
  for (int i = 0; i < 300; ++i) {
    const SensorSample z = moving_sample(i * kDt);
    SensorSample negated = z;
    if (flip(rng)) negated.orientation.coeffs() = -negated.orientation.coeffs();
    REQUIRE(plain.update(i * kDt, z, &a) == Result::ok);
    REQUIRE(flipped.update(i * kDt, negated, &b) == Result::ok);
    CHECK(rotation_angle_between(a.orientation, b.orientation) < 1e-3f);
    CHECK(b.orientation.dot(negated.orientation) >= 0.0f);
    CHECK((a.position - b.position).norm() == 0.0f);
  }
}

TEST_CASE("sensor filter: gaps and time going backwards restart it; bad input is refused") {
  SensorFilterOptions options;
  options.restart_gap_s = 0.1f;
  SensorFilter filter(options);
  SensorSample out;
  for (int i = 0; i < 30; ++i) REQUIRE(filter.update(i * kDt, moving_sample(i * kDt), &out) == Result::ok);
  // A jump after a long gap is taken as it is.
  SensorSample far = moving_sample(0.0);
  far.position += Vec3(1.0f, 0.0f, 0.0f);
  REQUIRE(filter.update(29 * kDt + 0.5, far, &out) == Result::ok);
  CHECK(out.position == far.position);
  // So is a sample earlier than the last.
  const SensorSample back = moving_sample(0.1);
  REQUIRE(filter.update(0.1, back, &out) == Result::ok);
  CHECK(out.position == back.position);
  // reset() forgets.
  filter.reset();
  const SensorSample next = moving_sample(0.2);
  REQUIRE(filter.update(0.2, next, &out) == Result::ok);
  CHECK(out.position == next.position);

  SensorSample nan = next;
  nan.position.x() = std::nanf("");
  CHECK(filter.update(0.3, nan, &out) == Result::invalid_argument);
  SensorSample zero = next;
  zero.orientation.coeffs().setZero();
  CHECK(filter.update(0.3, zero, &out) == Result::invalid_argument);
  CHECK(filter.update(std::nan(""), next, &out) == Result::invalid_argument);
  CHECK(filter.update(0.3, next, nullptr) == Result::invalid_argument);
  SensorFilterOptions bad;
  bad.position_process = 0.0f;
  SensorFilter refused(bad);
  CHECK(refused.update(0.0, next, &out) == Result::invalid_argument);
  CHECK_FALSE(bad.validate());
  CHECK(SensorFilterOptions{}.validate());
}

TEST_CASE("sensor filter, One-Euro kind: noise on a still sensor is reduced; a constant velocity is followed") {
  SensorFilterOptions options;
  options.kind = SensorFilterKind::kOneEuro;
  REQUIRE(options.validate());
  CHECK(std::string(sensor_filter_kind_name(options.kind)) == "one-euro");
  std::mt19937 rng(3);
  std::normal_distribution<float> noise(0.0f, 0.002f), angle(0.0f, 0.005f);
  SensorFilter still(options);
  SensorSample out;
  const SensorSample truth{Vec3(0.2f, 1.4f, 0.3f), Quat(Eigen::AngleAxisf(1.0f, Vec3(1, 2, 3).normalized()))};
  double in_sq = 0.0, out_sq = 0.0, in_rot = 0.0, out_rot = 0.0;
  for (int i = 0; i < 2000; ++i) {
    SensorSample z = truth;
    z.position += Vec3(noise(rng), noise(rng), noise(rng));
    z.orientation = (rotation_exp(Vec3(angle(rng), angle(rng), angle(rng))) * truth.orientation).normalized();
    REQUIRE(still.update(i * kDt, z, &out) == Result::ok);
    if (i < 100) continue;
    in_sq += (z.position - truth.position).squaredNorm();
    out_sq += (out.position - truth.position).squaredNorm();
    in_rot += rotation_angle_between(z.orientation, truth.orientation);
    out_rot += rotation_angle_between(out.orientation, truth.orientation);
  }
  MESSAGE("one-euro on a still sensor: position RMS " << std::sqrt(in_sq / 1900) * 1e3 << " -> "
                                                      << std::sqrt(out_sq / 1900) * 1e3 << " mm, rotation "
                                                      << in_rot / 1900 << " -> " << out_rot / 1900 << " rad");
  CHECK(out_sq < 0.5 * in_sq);
  CHECK(out_rot < 0.7 * in_rot);

  // At constant velocity the speed estimate settles and the cutoff rises: a bounded lag.
  SensorFilter moving(options);
  float position_error = 0.0f, rotation_error = 0.0f;
  for (int i = 0; i < 240; ++i) {
    const SensorSample z = moving_sample(i * kDt);
    REQUIRE(moving.update(i * kDt, z, &out) == Result::ok);
    if (i >= 120) {
      position_error = std::max(position_error, (out.position - z.position).norm());
      rotation_error = std::max(rotation_error, rotation_angle_between(out.orientation, z.orientation));
    }
  }
  MESSAGE("one-euro at constant velocity: position lag error " << position_error * 1e3f << " mm, rotation "
                                                               << radians_to_degrees(rotation_error) << " deg");
  CHECK(position_error < 0.02f);  // 1.2 m/s: under 1 frame of lag
  CHECK(rotation_error < 0.05f);  // 1.4 rad/s
  CHECK(position_error > 1e-4f);  // unlike the Kalman filter, it does lag

  options.position_beta = -1.0f;
  CHECK_FALSE(options.validate());
}
