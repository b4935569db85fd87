// Sensor features: invariance to where the performer stands and faces, SI derivatives.
#include <doctest/doctest.h>

#include <array>
#include <random>
#include <vector>

#include "sparsecap/core/sensor_features.h"

using namespace sparsecap;

namespace {

Quat random_quat(std::mt19937& rng) {
  std::normal_distribution<float> n(0.0f, 1.0f);
  return Quat(n(rng), n(rng), n(rng), n(rng)).normalized();
}

SensorSet all_terms_set(int sensors) {
  SensorSet set;
  const char* names[] = {"pelvis", "lhand", "rhand", "lankle", "rankle", "head"};
  for (int i = 0; i < sensors; ++i) REQUIRE(set.add(names[i], static_cast<JointIndex>(i)) == Result::ok);
  set.weights.c = {1, 1, 1, 1, 1, 1};
  return set;
}

std::vector<float> features(const SensorSet& set, const std::array<std::array<SensorSample, 6>, 3>& s, float dt) {
  std::vector<float> out(static_cast<std::size_t>(set.feature_dimension()));
  SensorFeatureJob job{&set, s[0], s[1], s[2], dt, out};
  REQUIRE(job.validate());
  REQUIRE(job.run() == Result::ok);
  return out;
}

}  // namespace

TEST_CASE("feature dimension follows the weights") {
  SensorSet set = all_terms_set(5);
  CHECK(set.feature_dimension() == 5 * 21);
  set.weights = MetricWeights{};  // paper: position, orientation, velocity
  CHECK(set.feature_dimension() == 5 * 12);
}

TEST_CASE("features do not depend on where the performer stands or which way they face") {
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> u(-1, 1);
  const SensorSet set = all_terms_set(5);
  for (int trial = 0; trial < 50; ++trial) {
    std::array<std::array<SensorSample, 6>, 3> samples{};
    for (auto& frame : samples) {
      for (auto& s : frame) s = {Vec3(u(rng), 1.0f + u(rng), u(rng)), random_quat(rng)};
    }
    // Keep the pelvis roughly upright so its facing is well defined.
    for (auto& frame : samples) {
      frame[0].orientation =
          Quat(Eigen::AngleAxisf(3 * u(rng), Vec3::UnitY())) * Quat(Eigen::AngleAxisf(0.3f * u(rng), Vec3::UnitX()));
    }
    const std::vector<float> a = features(set, samples, 1.0f / 60);
    // Move the whole performer: yaw about Y and translate horizontally (not vertically: the
    // pelvis height is a feature).
    const Transform move{Quat(Eigen::AngleAxisf(3 * u(rng), Vec3::UnitY())), Vec3(5 * u(rng), 0, 5 * u(rng))};
    auto moved = samples;
    for (auto& frame : moved) {
      for (auto& s : frame) s = {move * s.position, move.rotation * s.orientation};
    }
    const std::vector<float> b = features(set, moved, 1.0f / 60);
    REQUIRE(a.size() == b.size());
    float worst = 0;
    for (std::size_t i = 0; i < a.size(); ++i) worst = std::max(worst, std::abs(a[i] - b[i]) / (1.0f + std::abs(a[i])));
    CHECK(worst < 2e-3f);
  }
}

TEST_CASE("pelvis sits at the heading origin and derivatives are per second") {
  SensorSet set = all_terms_set(2);
  std::array<std::array<SensorSample, 6>, 3> s{};
  const float dt = 1.0f / 120;
  // The hand moves along world +X at 2 m/s and accelerates at 3 m/s^2; the pelvis, facing +Z,
  // stands at (4, 1, -2).
  for (int k = 0; k < 3; ++k) {
    const float t = -static_cast<float>(k) * dt;
    s[static_cast<std::size_t>(k)][0] = {Vec3(4, 1, -2), Quat::Identity()};
    s[static_cast<std::size_t>(k)][1] = {Vec3(4 + 2 * t + 1.5f * t * t, 1.5f, -2), Quat::Identity()};
  }
  const std::vector<float> f = features(set, s, dt);
  // Position term: sensor 0 then sensor 1.
  CHECK(f[0] == doctest::Approx(0).epsilon(1e-6));
  CHECK(f[1] == doctest::Approx(1));
  CHECK(f[2] == doctest::Approx(0).epsilon(1e-6));
  CHECK(f[3] == doctest::Approx(0).epsilon(1e-5));
  CHECK(f[4] == doctest::Approx(1.5));
  // Velocity term starts after 2 x 3 positions and 2 x 6 orientations.
  const std::size_t v = 6 + 12;
  CHECK(f[v + 3] == doctest::Approx(2.0f).epsilon(1e-2));  // backward difference: 2 - 1.5 dt
  const std::size_t acc = v + 6 + 6;
  CHECK(f[acc + 3] == doctest::Approx(3.0f).epsilon(2e-2));
}

TEST_CASE("rotation log and exp are inverse and sign independent") {
  std::mt19937 rng(12);
  for (int i = 0; i < 500; ++i) {
    const Quat q = random_quat(rng);
    const Quat minus_q(-q.w(), -q.x(), -q.y(), -q.z());
    CHECK((rotation_log(q) - rotation_log(minus_q)).norm() < 1e-4f);
    CHECK(rotation_angle_between(rotation_exp(rotation_log(q)), q) < 1e-3f);
  }
  CHECK(rotation_log(Quat::Identity()).norm() == 0.0f);
}

TEST_CASE("feature job rejects missing input") {
  const SensorSet set = all_terms_set(3);
  std::array<SensorSample, 2> too_few{};
  std::vector<float> out(200);
  SensorFeatureJob job{&set, too_few, too_few, too_few, 0.01f, out};
  CHECK_FALSE(job.validate());
  CHECK(job.run() == Result::invalid_argument);
}
