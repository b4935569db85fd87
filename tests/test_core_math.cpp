// Math identities on random rotations, Euler round trips and FK of a hand-built chain.
#include <doctest/doctest.h>

#include <array>
#include <random>

#include "sparsecap/core/forward_kinematics.h"
#include "sparsecap/core/math.h"

using namespace sparsecap;

namespace {

Quat random_quat(std::mt19937& rng) {
  std::normal_distribution<float> n(0.0f, 1.0f);
  return Quat(n(rng), n(rng), n(rng), n(rng)).normalized();
}

float max_abs_diff(const Mat3& a, const Mat3& b) { return (a - b).cwiseAbs().maxCoeff(); }

}  // namespace

TEST_CASE("quaternion to matrix and back is the same rotation") {
  std::mt19937 rng(1);
  for (int i = 0; i < 1000; ++i) {
    const Quat q = random_quat(rng);
    const Quat back(q.toRotationMatrix());
    CHECK(rotation_angle_between(q, back) < 1e-3f);
    CHECK(std::abs(std::abs(q.dot(back)) - 1.0f) < 1e-5f);
  }
}

TEST_CASE("quaternion product maps to the matrix product") {
  std::mt19937 rng(2);
  for (int i = 0; i < 1000; ++i) {
    const Quat a = random_quat(rng), b = random_quat(rng);
    CHECK(max_abs_diff((a * b).toRotationMatrix(), a.toRotationMatrix() * b.toRotationMatrix()) < 1e-5f);
  }
}

TEST_CASE("quaternion is Hamilton: i * j == k, and stored w, x, y, z through the constructor") {
  const Quat i(0, 1, 0, 0), j(0, 0, 1, 0);
  const Quat k = i * j;
  CHECK(k.w() == doctest::Approx(0));
  CHECK(k.z() == doctest::Approx(1));
  // A +90 degree turn about Y maps +Z onto +X (right-handed).
  const Quat y90(Eigen::AngleAxisf(kPi / 2, Vec3::UnitY()));
  CHECK((y90 * Vec3::UnitZ() - Vec3::UnitX()).norm() < 1e-6f);
}

TEST_CASE("sign of a quaternion does not change the rotation distance") {
  std::mt19937 rng(3);
  const Quat q = random_quat(rng);
  const Quat minus_q(-q.w(), -q.x(), -q.y(), -q.z());
  CHECK(rotation_angle_between(q, minus_q) < 1e-3f);
  CHECK(same_hemisphere(minus_q, q).dot(q) > 0.0f);
}

TEST_CASE("Euler round trips for all six orders") {
  std::mt19937 rng(4);
  std::uniform_real_distribution<float> outer(-kPi * 0.999f, kPi * 0.999f);
  std::uniform_real_distribution<float> middle(-kPi / 2 * 0.999f, kPi / 2 * 0.999f);
  for (EulerOrder order : kAllEulerOrders) {
    CAPTURE(euler_order_name(order));
    for (int i = 0; i < 500; ++i) {
      const Vec3 angles(outer(rng), middle(rng), outer(rng));
      const Quat q = quat_from_euler(order, angles);
      const Vec3 back = euler_from_quat(order, q);
      // Unique in this range: the angles themselves come back.
      CHECK((back - angles).cwiseAbs().maxCoeff() < 2e-3f);
      // And rotation -> angles -> rotation is the identity for any rotation.
      const Quat r = random_quat(rng);
      CHECK(rotation_angle_between(quat_from_euler(order, euler_from_quat(order, r)), r) < 1e-3f);
    }
    // Gimbal lock still gives the same rotation.
    for (float b : {kPi / 2, -kPi / 2}) {
      const Quat locked = quat_from_euler(order, Vec3(0.3f, b, -0.7f));
      CHECK(rotation_angle_between(quat_from_euler(order, euler_from_quat(order, locked)), locked) < 2e-3f);
    }
  }
}

TEST_CASE("Euler order composes listed-first outermost") {
  // ZXY: R = Rz(a) Rx(b) Ry(c).
  const Vec3 angles(0.1f, 0.2f, 0.3f);
  const Mat3 expected = (Eigen::AngleAxisf(0.1f, Vec3::UnitZ()) * Eigen::AngleAxisf(0.2f, Vec3::UnitX()) *
                         Eigen::AngleAxisf(0.3f, Vec3::UnitY()))
                            .toRotationMatrix();
  CHECK(max_abs_diff(quat_from_euler(EulerOrder::kZXY, angles).toRotationMatrix(), expected) < 1e-6f);
  CHECK(euler_axis(EulerOrder::kZXY, 0) == 2);
  CHECK(euler_axis(EulerOrder::kZXY, 1) == 0);
  CHECK(euler_axis(EulerOrder::kZXY, 2) == 1);
}

TEST_CASE("transform composition and inverse") {
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> u(-2, 2);
  for (int i = 0; i < 200; ++i) {
    const Transform a{random_quat(rng), Vec3(u(rng), u(rng), u(rng))};
    const Transform b{random_quat(rng), Vec3(u(rng), u(rng), u(rng))};
    const Vec3 p(u(rng), u(rng), u(rng));
    CHECK(((a * b) * p - a * (b * p)).norm() < 1e-5f);
    CHECK(((a.inverse() * a) * p - p).norm() < 1e-5f);
  }
}

TEST_CASE("FK of a hand-built chain gives the known answer") {
  // root at (1, 0, 0); an upper arm of 0.3 m along +X; a forearm of 0.25 m along +X; a hand
  // end site 0.1 m further. Rotate the shoulder +90 degrees about Z (arm points to +Y) and
  // the elbow +90 degrees about Z (forearm points to -X).
  Skeleton skeleton;
  JointIndex root{}, shoulder{}, elbow{};
  REQUIRE(skeleton.add_joint("root", kNoJoint, Vec3(0, 0, 0), &root) == Result::ok);
  REQUIRE(skeleton.add_joint("shoulder", root, Vec3(0.0f, 1.5f, 0.0f), &shoulder) == Result::ok);
  REQUIRE(skeleton.add_joint("elbow", shoulder, Vec3(0.3f, 0, 0), &elbow) == Result::ok);
  REQUIRE(skeleton.set_end_site(elbow, Vec3(0.25f, 0, 0)) == Result::ok);

  Pose pose = Pose::rest(skeleton);
  pose.local_translations[0] = Vec3(1, 0, 0);
  pose.local_rotations[1] = Quat(Eigen::AngleAxisf(kPi / 2, Vec3::UnitZ()));
  pose.local_rotations[2] = Quat(Eigen::AngleAxisf(kPi / 2, Vec3::UnitZ()));

  std::array<Transform, 3> world{};
  ForwardKinematicsJob job{&skeleton, &pose, world};
  REQUIRE(job.validate());
  REQUIRE(job.run() == Result::ok);
  CHECK((world[1].translation - Vec3(1, 1.5f, 0)).norm() < 1e-6f);
  CHECK((world[2].translation - Vec3(1, 1.8f, 0)).norm() < 1e-6f);
  CHECK((end_site_position(skeleton, elbow, world[2]) - Vec3(0.75f, 1.8f, 0)).norm() < 1e-6f);

  // A too-small output span is rejected, not overrun.
  std::array<Transform, 2> small{};
  ForwardKinematicsJob bad{&skeleton, &pose, small};
  CHECK_FALSE(bad.validate());
  CHECK(bad.run() == Result::invalid_argument);
}

TEST_CASE("skeleton rejects bad input with results") {
  Skeleton s;
  CHECK(s.add_joint("a", 3, Vec3::Zero()) == Result::bad_hierarchy);
  CHECK(s.add_joint("a", kNoJoint, Vec3::Zero()) == Result::ok);
  CHECK(s.add_joint("a", 0, Vec3::Zero()) == Result::invalid_argument);
  CHECK(s.add_joint("", 0, Vec3::Zero()) == Result::invalid_argument);
  CHECK(s.add_joint(std::string(kMaxJointNameLength + 1, 'x'), 0, Vec3::Zero()) == Result::capacity_exceeded);
  for (int i = 1; i < kMaxJoints; ++i) {
    CHECK(s.add_joint("j" + std::to_string(i), 0, Vec3::Zero()) == Result::ok);
  }
  CHECK(s.add_joint("overflow", 0, Vec3::Zero()) == Result::capacity_exceeded);
  CHECK(s.find("j5") == 5);
  CHECK(s.find("nope") == kNoJoint);
}
