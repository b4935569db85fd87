// Post-processing (paper 5.3): analytic two-bone IK and the temporal filter of eq. 6. Accuracy
// on hand-built and random chains, degenerate chains, the filter's lag and noise figures, and a
// proof that neither job allocates: every heap allocation of the process, malloc and operator
// new alike, is counted by the suites' shared counter (counting_allocator.h) around 10k runs of
// each job (single-threaded, no doctest assertion inside), Eigen's allocations assert meanwhile
// (EIGEN_RUNTIME_NO_MALLOC), and the counter is shown to see an operator new and a malloc.
//
// EIGEN_RUNTIME_NO_MALLOC makes Eigen check every heap allocation against
// set_is_malloc_allowed(); its check is an eigen_assert, off under NDEBUG, so this suite's
// eigen_assert stays on in every build type.
#include <cstdio>
#include <cstdlib>
#define EIGEN_RUNTIME_NO_MALLOC
#define eigen_assert(x)                                                                    \
  do {                                                                                     \
    if (!(x)) {                                                                            \
      std::fprintf(stderr, "%s:%d: Eigen assertion failed: %s\n", __FILE__, __LINE__, #x); \
      std::abort();                                                                        \
    }                                                                                      \
  } while (0)
#include <doctest/doctest.h>

#include <array>
#include <cmath>
#include <ctime>
#include <random>
#include <string>

#include "counting_allocator.h"
#include "sparsecap/core/forward_kinematics.h"
#include "sparsecap/core/sensor_features.h"
#include "sparsecap/core/temporal_filter.h"
#include "sparsecap/core/two_bone_ik.h"
#include "sparsecap/sim/humanoid.h"

using namespace sparsecap;

namespace {

using World = std::array<Transform, kMaxJoints>;

Quat random_quat(std::mt19937& rng) {
  std::normal_distribution<float> n(0.0f, 1.0f);
  return Quat(n(rng), n(rng), n(rng), n(rng)).normalized();
}

Vec3 random_unit(std::mt19937& rng) {
  std::normal_distribution<float> n(0.0f, 1.0f);
  Vec3 v(n(rng), n(rng), n(rng));
  while (v.norm() < 1e-3f) v = Vec3(n(rng), n(rng), n(rng));
  return v.normalized();
}

// A rotation of at most max_angle radians about a random axis.
Quat random_small_quat(std::mt19937& rng, float max_angle) {
  std::uniform_real_distribution<float> angle(-max_angle, max_angle);
  return Quat(Eigen::AngleAxisf(angle(rng), random_unit(rng)));
}

World fk(const Skeleton& skeleton, const Pose& pose) {
  World world{};
  const ForwardKinematicsJob job{&skeleton, &pose, world};
  REQUIRE(job.run() == Result::ok);
  return world;
}

JointIndex add(Skeleton& s, const char* name, JointIndex parent, const Vec3& offset) {
  JointIndex j = kNoJoint;
  REQUIRE(s.add_joint(name, parent, offset, &j) == Result::ok);
  return j;
}

// The project's humanoid with fingers and toes (sim::synth_humanoid): 43 joints in the
// database's T-pose (Y up, facing +Z, left hand toward +X).
Skeleton make_body() {
  const Skeleton s = sim::synth_humanoid({.fingers_and_toes = true});
  REQUIRE(s.joint_count() == 43);
  return s;
}

LimbChain chain_of(const Skeleton& s, const char* end) {
  LimbChain chain;
  REQUIRE(limb_chain_from_end(s, end, &chain) == Result::ok);
  return chain;
}

// The left arm of make_body at rest (along +X): the shoulder's position and the bone lengths.
struct ArmRest {
  Vec3 shoulder;
  float l1, l2;
};
ArmRest left_arm_rest(const Skeleton& s);

constexpr const char* kLimbEnds[] = {"lHand", "rHand", "lFoot", "rFoot"};

// A random, plausible body pose: every joint turned by up to max_angle.
Pose random_body_pose(const Skeleton& s, std::mt19937& rng, float max_angle) {
  Pose pose = Pose::rest(s);
  for (int j = 0; j < s.joint_count(); ++j)
    pose.local_rotations[static_cast<std::size_t>(j)] = random_small_quat(rng, max_angle);
  pose.local_translations[0] = Vec3(0.3f, 1.0f, -0.2f);
  return pose;
}

// A target the chain can reach: the end joint's world transform after turning only the chain's
// root, mid and end joints (everything else, so the bone lengths, unchanged).
Transform reachable_target(const Skeleton& s, const Pose& pose, const LimbChain& chain, std::mt19937& rng,
                           float max_angle) {
  Pose moved = pose;
  for (JointIndex j : {chain.root, chain.mid, chain.end}) {
    const auto i = static_cast<std::size_t>(j);
    moved.local_rotations[i] =
        max_angle >= kPi ? random_quat(rng) : random_small_quat(rng, max_angle) * moved.local_rotations[i];
  }
  return fk(s, moved)[static_cast<std::size_t>(chain.end)];
}

struct ChainGeometry {
  float l1, l2;
};
ChainGeometry geometry(const World& w, const LimbChain& c) {
  const Vec3 a = w[static_cast<std::size_t>(c.root)].translation;
  const Vec3 b = w[static_cast<std::size_t>(c.mid)].translation;
  const Vec3 e = w[static_cast<std::size_t>(c.end)].translation;
  return {(b - a).norm(), (e - b).norm()};
}

ArmRest left_arm_rest(const Skeleton& s) {
  const LimbChain arm = chain_of(s, "lHand");
  const World w = fk(s, Pose::rest(s));
  const ChainGeometry lengths = geometry(w, arm);
  return {w[static_cast<std::size_t>(arm.root)].translation, lengths.l1, lengths.l2};
}

// The part of v perpendicular to the unit axis u.
Vec3 perp(const Vec3& v, const Vec3& u) { return v - u * u.dot(v); }

bool all_finite(const Pose& pose) {
  for (int j = 0; j < pose.joint_count; ++j) {
    const auto i = static_cast<std::size_t>(j);
    if (!pose.local_rotations[i].coeffs().allFinite() || !pose.local_translations[i].allFinite()) return false;
  }
  return true;
}

struct Solve {
  Result result;
  TwoBoneIkReport report;
  World world;
};

Solve solve(const Skeleton& s, Pose* pose, const LimbChain& chain, const Vec3& position, const Quat& rotation,
            const TwoBoneIkOptions& options = {}) {
  Solve out{Result::ok, {}, {}};
  TwoBoneIkJob job;
  job.skeleton = &s;
  job.pose = pose;
  job.chain = chain;
  job.world_from_joint = out.world;
  job.target_position = position;
  job.target_rotation = rotation;
  job.options = options;
  job.out_report = &out.report;
  out.result = job.run();
  return out;
}

// A root, optional twist joints and a three-joint limb with random offsets and rotations.
struct RandomChain {
  Skeleton skeleton;
  LimbChain chain;
  Pose pose;
};
RandomChain random_chain(std::mt19937& rng) {
  std::uniform_real_distribution<float> length(0.05f, 0.5f);
  std::uniform_int_distribution<int> coin(0, 1);
  RandomChain rc;
  Skeleton& s = rc.skeleton;
  JointIndex prev = add(s, "base", kNoJoint, Vec3::Zero());
  if (coin(rng)) prev = add(s, "spine", prev, random_unit(rng) * length(rng));
  rc.chain.root = add(s, "root", prev, random_unit(rng) * length(rng));
  prev = rc.chain.root;
  if (coin(rng)) prev = add(s, "twist1", prev, random_unit(rng) * length(rng));
  rc.chain.mid = add(s, "mid", prev, random_unit(rng) * length(rng));
  prev = rc.chain.mid;
  if (coin(rng)) prev = add(s, "twist2", prev, random_unit(rng) * length(rng));
  rc.chain.end = add(s, "end", prev, random_unit(rng) * length(rng));
  if (coin(rng)) add(s, "tip", rc.chain.end, random_unit(rng) * length(rng));
  rc.pose = Pose::rest(s);
  for (int j = 0; j < s.joint_count(); ++j) rc.pose.local_rotations[static_cast<std::size_t>(j)] = random_quat(rng);
  std::uniform_real_distribution<float> place(-2.0f, 2.0f);
  rc.pose.local_translations[0] = Vec3(place(rng), place(rng), place(rng));
  return rc;
}

std::size_t at(JointIndex j) { return static_cast<std::size_t>(j); }

}  // namespace

// ================================================================ two-bone IK

TEST_CASE("limb chains derive from the end joint") {
  const Skeleton s = make_body();
  LimbChain c;
  REQUIRE(limb_chain_from_end(s, "lHand", &c) == Result::ok);
  CHECK(s.name(c.root) == "lShldr");
  CHECK(s.name(c.mid) == "lForeArm");
  CHECK(s.name(c.end) == "lHand");
  REQUIRE(limb_chain_from_end(s, "rFoot", &c) == Result::ok);
  CHECK(s.name(c.root) == "rThigh");
  CHECK(s.name(c.mid) == "rShin");
  CHECK(is_valid_limb_chain(s, c));
  CHECK(limb_chain_from_end(s, "nope", &c) == Result::not_found);
  CHECK(limb_chain_from_end(s, s.find("hip"), &c) == Result::bad_hierarchy);
  CHECK(limb_chain_from_end(s, s.find("abdomen"), &c) == Result::bad_hierarchy);
  CHECK(limb_chain_from_end(s, static_cast<JointIndex>(43), &c) == Result::invalid_argument);
  CHECK(limb_chain_from_end(s, s.find("lHand"), nullptr) == Result::invalid_argument);
  // Not descending: rejected.
  CHECK_FALSE(is_valid_limb_chain(s, LimbChain{s.find("lShldr"), s.find("rForeArm"), s.find("rHand")}));
  CHECK_FALSE(is_valid_limb_chain(s, LimbChain{s.find("lShldr"), s.find("lShldr"), s.find("lHand")}));
  // Twist joints in between are allowed.
  CHECK(is_valid_limb_chain(s, LimbChain{s.find("lCollar"), s.find("lForeArm"), s.find("lFinger00")}));
}

TEST_CASE("IK on a hand-built arm meets position and rotation") {
  const Skeleton s = make_body();
  const LimbChain arm = chain_of(s, "lHand");
  // The upper arm and forearm along +X at rest.
  const ArmRest rest = left_arm_rest(s);
  const Vec3 shoulder = rest.shoulder;
  struct Case {
    Vec3 position;
    Quat rotation;
  };
  const Case cases[] = {
      {shoulder + Vec3(0.3f, 0.0f, 0.2f), Quat(Eigen::AngleAxisf(0.5f, Vec3::UnitY()))},
      {shoulder + Vec3(0.1f, 0.35f, 0.1f), Quat(Eigen::AngleAxisf(-1.2f, Vec3::UnitZ()))},
      {shoulder + Vec3(-0.1f, -0.2f, 0.25f), Quat(Eigen::AngleAxisf(2.5f, Vec3(1, 1, 0).normalized()))},
      {shoulder + Vec3(0.0f, -0.5f, 0.0f), Quat::Identity()},
      {shoulder + Vec3(0.05f, 0.02f, -0.03f), Quat(Eigen::AngleAxisf(3.0f, Vec3::UnitX()))},
  };
  for (const Case& c : cases) {
    Pose pose = Pose::rest(s);
    // Bend the elbow a little forward so the current pose has a swivel plane.
    pose.local_rotations[at(arm.mid)] = Quat(Eigen::AngleAxisf(-0.3f, Vec3::UnitY()));
    const Solve r = solve(s, &pose, arm, c.position, c.rotation);
    REQUIRE(r.result == Result::ok);
    const World w = fk(s, pose);
    CHECK((w[at(arm.end)].translation - c.position).norm() < 1e-4f);
    CHECK(radians_to_degrees(rotation_angle_between(w[at(arm.end)].rotation, c.rotation)) < 0.05f);
    CHECK((w[at(arm.root)].translation - shoulder).norm() < 1e-6f);
    CHECK(r.report.reached);
    CHECK_FALSE(r.report.clamped);
    CHECK_FALSE(r.report.used_fallback_pole);
    CHECK(r.report.position_error_m < 1e-4f);
    // The job's world span matches a fresh FK of the new pose.
    for (int j = 0; j < s.joint_count(); ++j) {
      CHECK((r.world[static_cast<std::size_t>(j)].translation - w[static_cast<std::size_t>(j)].translation).norm() <
            1e-6f);
    }
    // Bone lengths unchanged.
    const ChainGeometry g = geometry(w, arm);
    CHECK(g.l1 == doctest::Approx(rest.l1).epsilon(1e-5));
    CHECK(g.l2 == doctest::Approx(rest.l2).epsilon(1e-5));
  }
}

TEST_CASE("IK on random reachable targets of random chains, swivel kept") {
  std::mt19937 rng(11);
  int solved = 0, swivel_checked = 0;
  float worst_position = 0.0f, worst_rotation_deg = 0.0f, worst_swivel_deg = 0.0f;
  for (int trial = 0; trial < 3000; ++trial) {
    RandomChain rc = random_chain(rng);
    const World before = fk(rc.skeleton, rc.pose);
    const ChainGeometry g = geometry(before, rc.chain);
    const Transform target = reachable_target(rc.skeleton, rc.pose, rc.chain, rng, kPi);
    const Vec3 a = before[at(rc.chain.root)].translation;
    const float d = (target.translation - a).norm();
    const float full = g.l1 + g.l2;
    if (d > 0.998f * full || d < std::abs(g.l1 - g.l2) + 0.002f * full) continue;  // outside the exact band
    ++solved;
    const Solve r = solve(rc.skeleton, &rc.pose, rc.chain, target.translation, target.rotation);
    REQUIRE(r.result == Result::ok);
    const World w = fk(rc.skeleton, rc.pose);
    const float position_error = (w[at(rc.chain.end)].translation - target.translation).norm();
    const float rotation_error =
        radians_to_degrees(rotation_angle_between(w[at(rc.chain.end)].rotation, target.rotation));
    worst_position = std::max(worst_position, position_error);
    worst_rotation_deg = std::max(worst_rotation_deg, rotation_error);
    CHECK(position_error < 1e-4f);
    CHECK(rotation_error < 0.05f);
    CHECK(r.report.reached);
    CHECK_FALSE(r.report.clamped);
    CHECK((w[at(rc.chain.root)].translation - a).norm() < 1e-5f);
    // Swivel: the mid joint stays on the side of the root-target axis it was on.
    const Vec3 u = (target.translation - a).normalized();
    const Vec3 side_before = perp(before[at(rc.chain.mid)].translation - a, u);
    const Vec3 side_after = perp(w[at(rc.chain.mid)].translation - a, u);
    if (side_before.norm() > 1e-2f * g.l1) {
      ++swivel_checked;
      CHECK(side_before.dot(side_after) > 0.0f);
      const float deg =
          radians_to_degrees(std::acos(std::clamp(side_before.normalized().dot(side_after.normalized()), -1.0f, 1.0f)));
      worst_swivel_deg = std::max(worst_swivel_deg, deg);
      CHECK(deg < 0.5f);
    }
  }
  CHECK(solved > 1000);
  CHECK(swivel_checked > 900);
  MESSAGE("random chains: " << solved << " solves, worst position error " << worst_position * 1e6f
                            << " um, worst rotation error " << worst_rotation_deg << " deg, worst swivel change "
                            << worst_swivel_deg << " deg over " << swivel_checked << " checks");
}

TEST_CASE("IK toward an unreachable target extends fully toward it and says so") {
  std::mt19937 rng(12);
  for (int trial = 0; trial < 500; ++trial) {
    RandomChain rc = random_chain(rng);
    const World before = fk(rc.skeleton, rc.pose);
    const ChainGeometry g = geometry(before, rc.chain);
    const Vec3 a = before[at(rc.chain.root)].translation;
    const Vec3 dir = random_unit(rng);
    std::uniform_real_distribution<float> factor(1.01f, 3.0f);
    const Vec3 t = a + dir * ((g.l1 + g.l2) * factor(rng));
    const Solve r = solve(rc.skeleton, &rc.pose, rc.chain, t, Quat::Identity());
    REQUIRE(r.result == Result::ok);
    const World w = fk(rc.skeleton, rc.pose);
    const Vec3 end = w[at(rc.chain.end)].translation;
    CHECK(r.report.clamped);
    CHECK_FALSE(r.report.reached);
    CHECK(r.report.solved_distance_m == doctest::Approx(0.999f * (g.l1 + g.l2)).epsilon(1e-5));
    CHECK((end - (a + dir * (0.999f * (g.l1 + g.l2)))).norm() < 1e-4f);
    CHECK(r.report.position_error_m == doctest::Approx((t - end).norm()).epsilon(1e-4));
    CHECK(radians_to_degrees(rotation_angle_between(w[at(rc.chain.end)].rotation, Quat::Identity())) < 0.05f);
  }
}

TEST_CASE("IK reach limits: too near, hard limit, soft limit") {
  const Skeleton s = make_body();
  const LimbChain arm = chain_of(s, "lHand");
  const ArmRest rest = left_arm_rest(s);
  const Vec3 shoulder = rest.shoulder;
  const float full = rest.l1 + rest.l2;
  Pose bent = Pose::rest(s);
  bent.local_rotations[at(arm.mid)] = Quat(Eigen::AngleAxisf(-0.5f, Vec3::UnitY()));

  SUBCASE("closer than |l1 - l2| folds to the minimum") {
    Pose pose = bent;
    const Solve r = solve(s, &pose, arm, shoulder + Vec3(0.01f, 0.0f, 0.01f), Quat::Identity());
    REQUIRE(r.result == Result::ok);
    CHECK(r.report.clamped);
    CHECK(r.report.solved_distance_m == doctest::Approx(0.03f).epsilon(1e-3));
    CHECK(all_finite(pose));
  }
  SUBCASE("soft reach approaches max_reach smoothly and monotonically") {
    TwoBoneIkOptions options;
    options.soften_start = 0.9f;
    float previous = 0.0f;
    for (float f = 0.80f; f < 1.5f; f += 0.01f) {
      Pose pose = bent;
      const Solve r = solve(s, &pose, arm, shoulder + Vec3(0.0f, 0.0f, f * full), Quat::Identity(), options);
      REQUIRE(r.result == Result::ok);
      const float used = r.report.solved_distance_m;
      CHECK(used < 0.999f * full + 1e-6f);
      CHECK(used >= previous);
      if (f < 0.895f) {
        CHECK(r.report.reached);
        CHECK(used == doctest::Approx(f * full).epsilon(1e-5));
      } else if (f > 0.905f) {
        CHECK(r.report.clamped);
      }
      // Continuous: no jump larger than the step.
      if (previous > 0.0f) CHECK(used - previous <= 0.0101f * full);
      previous = used;
    }
  }
  SUBCASE("max_reach 1 reaches a target at full length") {
    TwoBoneIkOptions options;
    options.max_reach = 1.0f;
    Pose pose = bent;
    const Solve r = solve(s, &pose, arm, shoulder + Vec3(0.0f, -full, 0.0f), Quat::Identity(), options);
    REQUIRE(r.result == Result::ok);
    CHECK(r.report.position_error_m < 1e-4f);
    CHECK(all_finite(pose));
  }
}

TEST_CASE("IK pole sources put the mid joint on the pole side") {
  const Skeleton s = make_body();
  const LimbChain arm = chain_of(s, "lHand");
  const ArmRest rest = left_arm_rest(s);
  const Vec3 shoulder = rest.shoulder;
  const Vec3 target = shoulder + Vec3(0.35f, 0.0f, 0.0f);  // along the arm: bends in any plane
  const Vec3 u = Vec3::UnitX();
  for (const Vec3& pole : {Vec3(0, 1, 0), Vec3(0, -1, 0), Vec3(0, 0, 1), Vec3(0.3f, -0.5f, -1)}) {
    for (SwivelSource source : {SwivelSource::kPoleDirection, SwivelSource::kPolePoint}) {
      Pose pose = Pose::rest(s);
      pose.local_rotations[at(arm.mid)] = Quat(Eigen::AngleAxisf(-0.4f, Vec3::UnitY()));  // elbow forward
      TwoBoneIkOptions options;
      options.swivel = source;
      options.pole = source == SwivelSource::kPoleDirection ? pole : Vec3(shoulder + Vec3(0.2f, 0, 0) + pole);
      const Solve r = solve(s, &pose, arm, target, Quat::Identity(), options);
      REQUIRE(r.result == Result::ok);
      CHECK(r.report.reached);
      CHECK_FALSE(r.report.used_fallback_pole);
      const World w = fk(s, pose);
      const Vec3 side = perp(w[at(arm.mid)].translation - shoulder, u).normalized();
      CHECK(side.dot(perp(pole, u).normalized()) > 0.9999f);
    }
  }
}

TEST_CASE("IK position-only mode leaves the end joint's local rotation") {
  const Skeleton s = make_body();
  const LimbChain leg = chain_of(s, "lFoot");
  Pose pose = Pose::rest(s);
  const Quat ankle = Quat(Eigen::AngleAxisf(0.4f, Vec3::UnitX()));
  pose.local_rotations[at(leg.end)] = ankle;
  TwoBoneIkOptions options;
  options.position_only = true;
  const Vec3 target = fk(s, pose)[at(leg.root)].translation + Vec3(0.0f, -0.6f, 0.3f);
  const Solve r = solve(s, &pose, leg, target, Quat(Eigen::AngleAxisf(2.0f, Vec3::UnitY())), options);
  REQUIRE(r.result == Result::ok);
  CHECK(r.report.reached);
  CHECK(rotation_angle_between(pose.local_rotations[at(leg.end)], ankle) < 1e-5f);
  const World w = fk(s, pose);
  CHECK((w[at(leg.end)].translation - target).norm() < 1e-4f);
}

TEST_CASE("IK degenerate chains and targets give finite results") {
  const Skeleton s = make_body();
  const LimbChain arm = chain_of(s, "lHand");
  const ArmRest rest = left_arm_rest(s);
  const Vec3 shoulder = rest.shoulder;
  const Quat rot(Eigen::AngleAxisf(0.7f, Vec3(1, 2, 3).normalized()));

  SUBCASE("straight chain, target along the arm: a fallback pole bends it") {
    Pose pose = Pose::rest(s);  // the T-pose arm is straight
    const Solve r = solve(s, &pose, arm, shoulder + Vec3(0.3f, 0, 0), rot);
    REQUIRE(r.result == Result::ok);
    CHECK(all_finite(pose));
    CHECK(r.report.used_fallback_pole);
    CHECK(r.report.reached);
    CHECK(radians_to_degrees(rotation_angle_between(fk(s, pose)[at(arm.end)].rotation, rot)) < 0.05f);
  }
  SUBCASE("straight chain with a caller fallback pole bends toward it") {
    Pose pose = Pose::rest(s);
    TwoBoneIkOptions options;
    options.fallback_pole_in_parent = Vec3(0, 0, 1);  // elbow forward, in the collar's frame
    const Solve r = solve(s, &pose, arm, shoulder + Vec3(0.3f, 0, 0), rot, options);
    REQUIRE(r.result == Result::ok);
    CHECK(r.report.used_fallback_pole);
    CHECK(r.report.reached);
    const World w = fk(s, pose);
    CHECK(perp(w[at(arm.mid)].translation - shoulder, Vec3::UnitX()).normalized().z() > 0.9999f);
  }
  SUBCASE("straight chain, target beyond reach along the arm") {
    Pose pose = Pose::rest(s);
    const Solve r = solve(s, &pose, arm, shoulder + Vec3(2.0f, 0, 0), rot);
    REQUIRE(r.result == Result::ok);
    CHECK(all_finite(pose));
    CHECK(r.report.clamped);
    CHECK((fk(s, pose)[at(arm.end)].translation - (shoulder + Vec3(0.999f * (rest.l1 + rest.l2), 0, 0))).norm() <
          1e-4f);
  }
  SUBCASE("straight chain, target off the line: the mid joint's current side is used") {
    Pose pose = Pose::rest(s);
    const Solve r = solve(s, &pose, arm, shoulder + Vec3(0.2f, 0.3f, 0), rot);
    REQUIRE(r.result == Result::ok);
    CHECK_FALSE(r.report.used_fallback_pole);
    CHECK(r.report.reached);
  }
  SUBCASE("target exactly on the root joint") {
    for (int bend = 0; bend < 2; ++bend) {
      Pose pose = Pose::rest(s);
      if (bend) pose.local_rotations[at(arm.mid)] = Quat(Eigen::AngleAxisf(-1.0f, Vec3::UnitY()));
      const Solve r = solve(s, &pose, arm, shoulder, rot);
      REQUIRE(r.result == Result::ok);
      CHECK(all_finite(pose));
      CHECK(r.report.clamped);
      CHECK(r.report.position_error_m == doctest::Approx(0.03f).epsilon(1e-3));  // |l1 - l2|
    }
  }
  SUBCASE("fully folded chain") {
    Pose pose = Pose::rest(s);
    pose.local_rotations[at(arm.mid)] = Quat(Eigen::AngleAxisf(kPi, Vec3::UnitY()));
    const Solve r = solve(s, &pose, arm, shoulder + Vec3(0.1f, 0.2f, 0.3f), rot);
    REQUIRE(r.result == Result::ok);
    CHECK(all_finite(pose));
    CHECK(r.report.reached);
  }
  SUBCASE("zero-length bones") {
    // which: 0 upper bone zero, 1 lower bone zero, 2 both zero.
    for (int which = 0; which < 3; ++which) {
      Skeleton z;
      const JointIndex base = add(z, "base", kNoJoint, Vec3(0, 1, 0));
      const JointIndex root = add(z, "root", base, Vec3(0.1f, 0, 0));
      const JointIndex mid = add(z, "mid", root, which == 1 ? Vec3(0.3f, 0, 0) : Vec3::Zero());
      const JointIndex end = add(z, "end", mid, which == 0 ? Vec3(0.25f, 0, 0) : Vec3::Zero());
      const LimbChain c{root, mid, end};
      for (const Vec3& t : {Vec3(0.1f, 1.3f, 0.0f), Vec3(0.1f, 1.25f, 0.0f), Vec3(0.1f, 1.0f, 0.0f),
                            Vec3(0.4f, 1.0f, 0.0f), Vec3(0.1f, 1.0f, 0.3f)}) {
        Pose pose = Pose::rest(z);
        const Solve r = solve(z, &pose, c, t, rot);
        REQUIRE(r.result == Result::ok);
        CHECK(all_finite(pose));
        const World w = fk(z, pose);
        CHECK(radians_to_degrees(rotation_angle_between(w[at(end)].rotation, rot)) < 0.05f);
        const float reach = which == 0 ? 0.25f : which == 1 ? 0.3f : 0.0f;
        const float dist = (t - Vec3(0.1f, 1.0f, 0.0f)).norm();
        if (std::abs(dist - reach) < 1e-6f && dist > 0.0f) {
          CHECK(r.report.reached);  // a rigid chain of the right length still aims
        }
        // A rigid chain points at the target when it can.
        if (reach > 0.0f && dist > 0.0f) {
          const Vec3 e = w[at(end)].translation - Vec3(0.1f, 1.0f, 0.0f);
          CHECK(e.normalized().dot((t - Vec3(0.1f, 1.0f, 0.0f)).normalized()) > 0.99999f);
        }
      }
    }
  }
  SUBCASE("rest-bend fallback for a straightened chain") {
    Skeleton leg;
    add(leg, "hip", kNoJoint, Vec3(0, 1, 0));
    const JointIndex thigh = add(leg, "thigh", 0, Vec3(0.1f, 0, 0));
    const JointIndex shin = add(leg, "shin", thigh, Vec3(0, -0.4f, 0.03f));  // knee forward at rest
    const JointIndex foot = add(leg, "foot", shin, Vec3(0, -0.4f, -0.03f));
    Pose pose = Pose::rest(leg);
    // Straighten the knee: the shin continues the thigh's direction.
    pose.local_rotations[at(shin)] = Quat::FromTwoVectors(Vec3(0, -0.4f, -0.03f), Vec3(0, -0.4f, 0.03f));
    const World w0 = fk(leg, pose);
    const Vec3 a = w0[at(thigh)].translation;
    const Vec3 dir = (w0[at(foot)].translation - a).normalized();
    const Solve r = solve(leg, &pose, LimbChain{thigh, shin, foot}, a + dir * 0.6f, Quat::Identity());
    REQUIRE(r.result == Result::ok);
    CHECK(r.report.used_fallback_pole);
    CHECK(r.report.reached);
    const World w = fk(leg, pose);
    CHECK(perp(w[at(shin)].translation - a, dir).normalized().z() > 0.99f);  // the knee goes forward
  }
}

TEST_CASE("IK stays finite on random degenerate chains, targets and poles") {
  std::mt19937 rng(15);
  std::uniform_int_distribution<int> pick(0, 5);
  long fallbacks = 0;
  for (int trial = 0; trial < 3000; ++trial) {
    RandomChain rc = random_chain(rng);
    // Zero some bones, straighten or fold some chains.
    Skeleton& s = rc.skeleton;
    Skeleton z;
    for (int j = 0; j < s.joint_count(); ++j) {
      const auto joint = static_cast<JointIndex>(j);
      const bool zero = (joint == rc.chain.mid || joint == rc.chain.end) && pick(rng) == 0;
      add(z, std::string(s.name(joint)).c_str(), s.parent(joint), zero ? Vec3::Zero() : s.rest_offset(joint));
    }
    s = z;
    if (pick(rng) < 2) {
      for (int j = rc.chain.root + 1; j < s.joint_count(); ++j)
        rc.pose.local_rotations[static_cast<std::size_t>(j)] = Quat::Identity();
    }
    const World w0 = fk(s, rc.pose);
    const Vec3 a = w0[at(rc.chain.root)].translation;
    const Vec3 c = w0[at(rc.chain.end)].translation;
    const Vec3 b = w0[at(rc.chain.mid)].translation;
    Vec3 t;
    switch (pick(rng)) {
      case 0: t = a; break;                   // on the root
      case 1: t = a + (c - a) * 0.5f; break;  // along the current chain
      case 2: t = a + (c - a) * 3.0f; break;  // beyond, along the chain
      case 3: t = a + (b - a) * 0.7f; break;  // along the upper bone
      default: t = a + random_unit(rng) * std::uniform_real_distribution<float>(0.0f, 1.5f)(rng); break;
    }
    TwoBoneIkOptions options;
    options.swivel = static_cast<SwivelSource>(pick(rng) % 3);
    options.pole = pick(rng) == 0 ? Vec3::Zero() : pick(rng) == 1 ? (t - a) : random_unit(rng);
    if (options.swivel == SwivelSource::kPolePoint && pick(rng) == 0) options.pole = a;
    if (pick(rng) == 0) options.soften_start = 0.8f;
    if (pick(rng) == 0) options.position_only = true;
    const Solve r = solve(s, &rc.pose, rc.chain, t, random_quat(rng), options);
    REQUIRE(r.result == Result::ok);
    CHECK(all_finite(rc.pose));
    const World w = fk(s, rc.pose);
    bool finite = true;
    for (int j = 0; j < s.joint_count(); ++j) {
      finite = finite && w[static_cast<std::size_t>(j)].translation.allFinite() &&
               w[static_cast<std::size_t>(j)].rotation.coeffs().allFinite();
    }
    CHECK(finite);
    CHECK(std::isfinite(r.report.position_error_m));
    CHECK((w[at(rc.chain.root)].translation - a).norm() < 1e-5f);
    if (!r.report.clamped) CHECK(r.report.reached);  // an unclamped target is met, fallback or not
    fallbacks += r.report.used_fallback_pole ? 1 : 0;
  }
  CHECK(fallbacks > 100);  // the degenerate paths were exercised
  MESSAGE("degenerate fuzz: fallback pole used in " << fallbacks << " of 3000 solves");
}

TEST_CASE("IK rejects bad input and changes nothing") {
  const Skeleton s = make_body();
  const LimbChain arm = chain_of(s, "lHand");
  std::mt19937 rng(13);
  const Pose original = random_body_pose(s, rng, 0.5f);
  World world{};
  auto expect_invalid = [&](TwoBoneIkJob job) {
    Pose pose = original;
    job.pose = job.pose == nullptr ? nullptr : &pose;
    CHECK_FALSE(job.validate());
    CHECK(job.run() == Result::invalid_argument);
    for (int j = 0; j < s.joint_count(); ++j) {
      CHECK((pose.local_rotations[static_cast<std::size_t>(j)].coeffs() ==
             original.local_rotations[static_cast<std::size_t>(j)].coeffs()));
    }
  };
  Pose dummy = original;
  TwoBoneIkJob good;
  good.skeleton = &s;
  good.pose = &dummy;
  good.chain = arm;
  good.world_from_joint = world;
  good.target_position = Vec3(0.5f, 1.4f, 0.2f);
  CHECK(good.validate());

  TwoBoneIkJob j = good;
  j.skeleton = nullptr;
  expect_invalid(j);
  j = good;
  j.pose = nullptr;
  expect_invalid(j);
  j = good;
  j.chain = LimbChain{arm.end, arm.mid, arm.root};
  expect_invalid(j);
  j = good;
  j.world_from_joint = std::span<Transform>(world.data(), 10);
  expect_invalid(j);
  j = good;
  j.target_position = Vec3(NAN, 0, 0);
  expect_invalid(j);
  j = good;
  j.target_rotation = Quat(0, 0, 0, 0);
  expect_invalid(j);
  j = good;
  j.target_rotation = Quat(INFINITY, 0, 0, 0);
  expect_invalid(j);
  j = good;
  j.options.max_reach = 0.0f;
  expect_invalid(j);
  j = good;
  j.options.max_reach = 1.5f;
  expect_invalid(j);
  j = good;
  j.options.soften_start = -1.0f;
  expect_invalid(j);
  j = good;
  j.options.pole = Vec3(0, NAN, 0);
  expect_invalid(j);
  j = good;
  j.options.swivel = static_cast<SwivelSource>(7);
  expect_invalid(j);

  LimbTargetList list;
  for (int i = 0; i < kMaxSensors; ++i)
    CHECK(list.add(LimbTarget{arm, Vec3::Zero(), Quat::Identity(), {}}) == Result::ok);
  CHECK(list.add(LimbTarget{}) == Result::capacity_exceeded);
  list.targets[3].chain = LimbChain{};
  Pose pose = original;
  std::array<TwoBoneIkReport, 2> few{};
  MultiLimbIkJob multi{&s, &pose, &list, world, false, {}};
  CHECK_FALSE(multi.validate());  // one bad chain fails the whole job
  list.targets[3].chain = arm;
  CHECK(multi.validate());
  multi.out_reports = few;
  CHECK_FALSE(multi.validate());  // too few reports
  CHECK(multi.run() == Result::invalid_argument);
}

TEST_CASE("multi-limb IK puts both hands and both ankles on their targets") {
  const Skeleton s = make_body();
  std::mt19937 rng(14);
  for (int trial = 0; trial < 200; ++trial) {
    Pose pose = random_body_pose(s, rng, 0.6f);
    const Pose before = pose;
    LimbTargetList list;
    for (const char* end : kLimbEnds) {
      const LimbChain c = chain_of(s, end);
      const Transform t = reachable_target(s, pose, c, rng, 0.8f);
      REQUIRE(list.add(LimbTarget{c, t.translation, t.rotation, {}}) == Result::ok);
    }
    World world{};
    std::array<TwoBoneIkReport, kMaxSensors> reports{};
    const MultiLimbIkJob job{&s, &pose, &list, world, false, reports};
    REQUIRE(job.validate());
    REQUIRE(job.run() == Result::ok);
    const World w = fk(s, pose);
    for (int i = 0; i < list.count; ++i) {
      const LimbTarget& t = list.targets[static_cast<std::size_t>(i)];
      const float full = geometry(w, t.chain).l1 + geometry(w, t.chain).l2;
      const float d = (t.position - w[at(t.chain.root)].translation).norm();
      if (d > 0.999f * full * (1.0f + 1e-5f)) {
        CHECK(reports[static_cast<std::size_t>(i)].clamped);
        continue;
      }
      if (d > 0.998f * full) continue;  // at the limit: not checked either way
      CHECK(reports[static_cast<std::size_t>(i)].reached);
      CHECK((w[at(t.chain.end)].translation - t.position).norm() < 1e-4f);
      CHECK(radians_to_degrees(rotation_angle_between(w[at(t.chain.end)].rotation, t.rotation)) < 0.05f);
    }
    // The world span matches the new pose everywhere; joints off the limbs keep their rotations.
    for (int j = 0; j < s.joint_count(); ++j) {
      const auto i = static_cast<std::size_t>(j);
      CHECK((world[i].translation - w[i].translation).norm() < 1e-5f);
      CHECK(rotation_angle_between(world[i].rotation, w[i].rotation) < 1e-4f);
    }
    for (const char* name : {"hip", "chest", "head", "lCollar", "rCollar", "lFinger12", "rToe"}) {
      const auto i = at(s.find(name));
      CHECK((pose.local_rotations[i].coeffs() == before.local_rotations[i].coeffs()));
    }
  }
}

// ================================================================ temporal filter

namespace {

// A random pose of n joints with arbitrary rotations.
Pose random_pose(int n, std::mt19937& rng) {
  Pose pose;
  pose.joint_count = n;
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  for (int j = 0; j < n; ++j) {
    pose.local_rotations[static_cast<std::size_t>(j)] = random_quat(rng);
    pose.local_translations[static_cast<std::size_t>(j)] = Vec3(u(rng), u(rng), u(rng));
  }
  return pose;
}

float max_rotation_difference(const Pose& a, const Pose& b) {
  float worst = 0.0f;
  for (int j = 0; j < a.joint_count; ++j) {
    const auto i = static_cast<std::size_t>(j);
    worst = std::max(worst, rotation_angle_between(a.local_rotations[i], b.local_rotations[i]));
  }
  return worst;
}

// True when every joint's rotation has bit-identical coefficients: the claim a pass-through
// makes. (rotation_angle_between of equal quaternions can be 1e-16 rad rather than 0 where the
// compiler contracts products into FMAs, as GCC does on aarch64.)
bool identical_rotations(const Pose& a, const Pose& b) {
  for (int j = 0; j < a.joint_count; ++j) {
    const auto i = static_cast<std::size_t>(j);
    if (a.local_rotations[i].coeffs() != b.local_rotations[i].coeffs()) return false;
  }
  return true;
}

float max_translation_difference(const Pose& a, const Pose& b) {
  float worst = 0.0f;
  for (int j = 0; j < a.joint_count; ++j) {
    const auto i = static_cast<std::size_t>(j);
    worst = std::max(worst, (a.local_translations[i] - b.local_translations[i]).norm());
  }
  return worst;
}

// Steady-state lag, in frames, of a rotation turning at omega rad/frame about a fixed axis per
// joint and a root translation moving at 0.01 m/frame.
struct Lag {
  float rotation_frames, translation_frames;
};
Lag measure_lag(const TemporalFilterOptions& options) {
  std::mt19937 rng(21);
  constexpr int kJoints = 43;
  std::array<Vec3, kJoints> axis{};
  std::array<Quat, kJoints> start{};
  for (int j = 0; j < kJoints; ++j) {
    axis[static_cast<std::size_t>(j)] = random_unit(rng);
    start[static_cast<std::size_t>(j)] = random_quat(rng);
  }
  const float omega = degrees_to_radians(3.0f);
  const Vec3 velocity(0.01f, -0.004f, 0.002f);
  TemporalFilter filter(options);
  Pose in, out;
  in.joint_count = kJoints;
  Lag worst{0.0f, 0.0f}, first{-1.0f, -1.0f};
  for (int t = 0; t < 60; ++t) {
    for (int j = 0; j < kJoints; ++j) {
      const auto i = static_cast<std::size_t>(j);
      in.local_rotations[i] = Quat(Eigen::AngleAxisf(omega * static_cast<float>(t), axis[i])) * start[i];
      in.local_translations[i] = Vec3(0.1f, 0.9f, 0.0f) + velocity * static_cast<float>(t);
    }
    REQUIRE(filter.run(in, &out) == Result::ok);
    if (t < 40) continue;  // settle (poles of modulus 0.35: 1e-18 after 40 frames)
    for (int j = 0; j < kJoints; ++j) {
      const auto i = static_cast<std::size_t>(j);
      // The lag as a signed angle about the joint's axis (world-side rotation).
      const float lag = rotation_log(in.local_rotations[i] * out.local_rotations[i].conjugate()).dot(axis[i]) / omega;
      if (first.rotation_frames < 0.0f) first.rotation_frames = lag;
      CHECK(std::abs(lag - first.rotation_frames) < 2e-3f);  // the same for every joint and frame
      worst.rotation_frames = std::max(worst.rotation_frames, lag);
    }
    const float lag_t = (in.local_translations[0] - out.local_translations[0]).dot(velocity) / velocity.squaredNorm();
    worst.translation_frames = std::max(worst.translation_frames, lag_t);
  }
  return worst;
}

}  // namespace

TEST_CASE("filter: first two frames pass through, then it filters; reset starts over") {
  std::mt19937 rng(20);
  TemporalFilter filter;
  Pose out;
  const Pose p0 = random_pose(43, rng), p1 = random_pose(43, rng), p2 = random_pose(43, rng);
  CHECK(filter.history_size() == 0);
  REQUIRE(filter.run(p0, &out) == Result::ok);
  CHECK_FALSE(filter.last_filtered());
  CHECK(identical_rotations(out, p0));
  REQUIRE(filter.run(p1, &out) == Result::ok);
  CHECK_FALSE(filter.last_filtered());
  CHECK(identical_rotations(out, p1));
  CHECK(filter.history_size() == 2);
  REQUIRE(filter.run(p2, &out) == Result::ok);
  CHECK(filter.last_filtered());
  CHECK(max_rotation_difference(out, p2) > 0.01f);
  filter.reset();
  CHECK(filter.history_size() == 0);
  REQUIRE(filter.run(p2, &out) == Result::ok);
  CHECK_FALSE(filter.last_filtered());
  CHECK(identical_rotations(out, p2));
}

TEST_CASE("filter: a constant pose stays constant") {
  std::mt19937 rng(22);
  const Pose p = random_pose(43, rng);
  for (FilterHistory history : {FilterHistory::kFilteredOutput, FilterHistory::kRawInput}) {
    TemporalFilterOptions options;
    options.history = history;
    options.filter_joint_translations = true;
    TemporalFilter filter(options);
    Pose out;
    for (int t = 0; t < 100; ++t) {
      REQUIRE(filter.run(p, &out) == Result::ok);
      CHECK(max_rotation_difference(out, p) < 1e-5f);
      CHECK(max_translation_difference(out, p) < 1e-6f);
    }
  }
}

TEST_CASE("filter: constant angular velocity passes with the predicted bounded lag") {
  // Linear analysis (temporal_filter.h): filtered history a(1-b)/(1-a), raw history a(1-b).
  TemporalFilterOptions paper;
  const Lag filtered = measure_lag(paper);
  CHECK(filtered.rotation_frames == doctest::Approx(0.3 * 0.6 / 0.7).epsilon(1e-2));
  CHECK(filtered.translation_frames == doctest::Approx(0.3 * 0.6 / 0.7).epsilon(1e-3));

  TemporalFilterOptions no_prediction;
  no_prediction.beta = 0.0f;
  const Lag plain = measure_lag(no_prediction);
  CHECK(plain.rotation_frames == doctest::Approx(0.3 / 0.7).epsilon(1e-2));

  TemporalFilterOptions raw;
  raw.history = FilterHistory::kRawInput;
  const Lag fir = measure_lag(raw);
  CHECK(fir.rotation_frames == doctest::Approx(0.3 * 0.6).epsilon(1e-2));
  CHECK(fir.translation_frames == doctest::Approx(0.3 * 0.6).epsilon(1e-3));
  CHECK(filtered.rotation_frames < plain.rotation_frames);

  MESSAGE("lag at constant velocity (frames): filtered history "
          << filtered.rotation_frames << " (rotation), " << filtered.translation_frames
          << " (root translation); without prediction (beta 0) " << plain.rotation_frames << "; raw-input history "
          << fir.rotation_frames);
}

TEST_CASE("filter: noise on a constant-velocity sequence is reduced") {
  constexpr int kJoints = 43, kFrames = 2000;
  const float omega = degrees_to_radians(2.0f), noise = degrees_to_radians(1.0f);
  for (FilterHistory history : {FilterHistory::kFilteredOutput, FilterHistory::kRawInput}) {
    std::mt19937 rng(23);
    std::array<Vec3, kJoints> axis{};
    for (auto& a : axis) a = random_unit(rng);
    std::normal_distribution<float> n(0.0f, noise);
    std::normal_distribution<float> nt(0.0f, 0.005f);
    TemporalFilterOptions options;
    options.history = history;
    TemporalFilter filter(options);
    Pose in, out, prev_in, prev_out;
    in.joint_count = kJoints;
    double in_sum = 0, in_sq = 0, out_sum = 0, out_sq = 0;
    double tin_sq = 0, tout_sq = 0;
    long count = 0, tcount = 0;
    for (int t = 0; t < kFrames; ++t) {
      for (int j = 0; j < kJoints; ++j) {
        const auto i = static_cast<std::size_t>(j);
        in.local_rotations[i] = rotation_exp(Vec3(n(rng), n(rng), n(rng))) *
                                Quat(Eigen::AngleAxisf(omega * static_cast<float>(t), axis[i]));
        in.local_translations[i] = Vec3(0.002f * static_cast<float>(t) + nt(rng), 1.0f + nt(rng), nt(rng));
      }
      REQUIRE(filter.run(in, &out) == Result::ok);
      if (t > 10) {
        for (int j = 0; j < kJoints; ++j) {
          const auto i = static_cast<std::size_t>(j);
          // Frame-to-frame angular step minus the noise-free step omega * axis.
          const Vec3 din =
              rotation_log(in.local_rotations[i] * prev_in.local_rotations[i].conjugate()) - omega * axis[i];
          const Vec3 dout =
              rotation_log(out.local_rotations[i] * prev_out.local_rotations[i].conjugate()) - omega * axis[i];
          for (int k = 0; k < 3; ++k) {
            in_sum += din[k];
            in_sq += static_cast<double>(din[k]) * din[k];
            out_sum += dout[k];
            out_sq += static_cast<double>(dout[k]) * dout[k];
          }
          count += 3;
        }
        const Vec3 tin = in.local_translations[0] - prev_in.local_translations[0] - Vec3(0.002f, 0, 0);
        const Vec3 tout = out.local_translations[0] - prev_out.local_translations[0] - Vec3(0.002f, 0, 0);
        tin_sq += tin.squaredNorm();
        tout_sq += tout.squaredNorm();
        ++tcount;
      }
      prev_in = in;
      prev_out = out;
    }
    const double in_var = in_sq / count - (in_sum / count) * (in_sum / count);
    const double out_var = out_sq / count - (out_sum / count) * (out_sum / count);
    const double ratio = out_var / in_var;
    const double translation_ratio = (tout_sq / tcount) / (tin_sq / tcount);
    // White noise through the linear filter: sum of the squared impulse-response differences over
    // 2 (the raw steps' gain). Filtered history 0.3616; raw history (0.7, 0.42, -0.12) 0.4372.
    const double expected = history == FilterHistory::kFilteredOutput ? 0.3616 : 0.4372;
    CHECK(ratio < 0.8);
    CHECK(ratio == doctest::Approx(expected).epsilon(0.1));
    CHECK(translation_ratio == doctest::Approx(expected).epsilon(0.1));
    const std::string label = history == FilterHistory::kFilteredOutput ? "filtered history" : "raw-input history";
    MESSAGE(label << ": variance of frame-to-frame rotation steps, output / input = " << ratio
                  << "; root translation steps " << translation_ratio);
  }
}

TEST_CASE("filter: alpha 0 passes through; sign-flipped quaternions change nothing; in place") {
  std::mt19937 rng(24);
  std::uniform_int_distribution<int> coin(0, 1);
  TemporalFilterOptions zero;
  zero.alpha = 0.0f;
  TemporalFilter pass(zero);
  TemporalFilter plain, flipped, in_place;
  Pose base = random_pose(43, rng);
  for (int t = 0; t < 200; ++t) {
    for (int j = 0; j < base.joint_count; ++j) {
      const auto i = static_cast<std::size_t>(j);
      base.local_rotations[i] = (random_small_quat(rng, 0.1f) * base.local_rotations[i]).normalized();
    }
    Pose negated = base;
    for (int j = 0; j < base.joint_count; ++j) {
      const auto i = static_cast<std::size_t>(j);
      if (coin(rng)) negated.local_rotations[i].coeffs() = -negated.local_rotations[i].coeffs();
    }
    Pose out_pass, out_plain, out_flipped;
    REQUIRE(pass.run(negated, &out_pass) == Result::ok);
    CHECK(max_rotation_difference(out_pass, base) < 1e-6f);
    CHECK(max_translation_difference(out_pass, base) == 0.0f);
    for (int j = 0; j < base.joint_count; ++j) {
      const auto i = static_cast<std::size_t>(j);
      CHECK((out_pass.local_rotations[i].coeffs() - negated.local_rotations[i].coeffs()).norm() < 1e-6f);
    }
    REQUIRE(plain.run(base, &out_plain) == Result::ok);
    REQUIRE(flipped.run(negated, &out_flipped) == Result::ok);
    CHECK(max_rotation_difference(out_plain, out_flipped) < 1e-4f);
    CHECK(all_finite(out_flipped));
    // Output keeps the input's sign (its hemisphere).
    for (int j = 0; j < base.joint_count; ++j) {
      const auto i = static_cast<std::size_t>(j);
      CHECK(out_flipped.local_rotations[i].dot(negated.local_rotations[i]) >= 0.0f);
    }
    Pose same = base;
    REQUIRE(in_place.run(same, &same) == Result::ok);
    CHECK(identical_rotations(same, out_plain));
    CHECK(max_translation_difference(same, out_plain) == 0.0f);
  }
}

TEST_CASE("filter: replace_last_output feeds the shown pose back into the prediction") {
  std::mt19937 rng(26);
  const Pose p0 = random_pose(43, rng), p1 = random_pose(43, rng), shown = random_pose(43, rng),
             p2 = random_pose(43, rng);
  TemporalFilter with_feedback, reference;
  Pose out, expected;
  CHECK(with_feedback.replace_last_output(shown) == Result::invalid_argument);  // empty history
  REQUIRE(with_feedback.run(p0, &out) == Result::ok);
  REQUIRE(with_feedback.run(p1, &out) == Result::ok);
  REQUIRE(with_feedback.replace_last_output(shown) == Result::ok);
  REQUIRE(with_feedback.run(p2, &out) == Result::ok);
  REQUIRE(reference.run(p0, &expected) == Result::ok);
  REQUIRE(reference.run(shown, &expected) == Result::ok);
  REQUIRE(reference.run(p2, &expected) == Result::ok);
  CHECK(identical_rotations(out, expected));
  CHECK(max_translation_difference(out, expected) == 0.0f);
  CHECK(with_feedback.replace_last_output(random_pose(10, rng)) == Result::invalid_argument);
  TemporalFilterOptions raw;
  raw.history = FilterHistory::kRawInput;
  TemporalFilter raw_filter(raw);
  REQUIRE(raw_filter.run(p0, &out) == Result::ok);
  CHECK(raw_filter.replace_last_output(shown) == Result::invalid_argument);
}

TEST_CASE("filter: bad options and joint-count changes are rejected") {
  std::mt19937 rng(25);
  TemporalFilter filter;
  TemporalFilterOptions bad;
  bad.alpha = 1.5f;
  CHECK(filter.set_options(bad) == Result::invalid_argument);
  bad = {};
  bad.beta = NAN;
  CHECK(filter.set_options(bad) == Result::invalid_argument);
  CHECK(filter.options().alpha == 0.3f);
  Pose out;
  const Pose p = random_pose(43, rng), q = random_pose(20, rng);
  CHECK(filter.run(p, nullptr) == Result::invalid_argument);
  REQUIRE(filter.run(p, &out) == Result::ok);
  CHECK(filter.run(q, &out) == Result::invalid_argument);
  filter.reset();
  CHECK(filter.run(q, &out) == Result::ok);
  Pose huge = p;
  huge.joint_count = kMaxJoints + 1;
  filter.reset();
  CHECK(filter.run(huge, &out) == Result::invalid_argument);
  TemporalFilter broken(TemporalFilterOptions{2.0f, 0.4f, FilterHistory::kFilteredOutput, true, false});
  CHECK(broken.run(p, &out) == Result::invalid_argument);
}

// ================================================================ allocation and timing

namespace {
// CPU time of this thread, microseconds: less disturbed than wall time on a loaded machine.
double thread_cpu_us() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) * 1e6 + static_cast<double>(ts.tv_nsec) * 1e-3;
}
}  // namespace

TEST_CASE("IK and filter run() never allocate; timings") {
  const Skeleton s = make_body();
  std::mt19937 rng(30);
  constexpr int kVariants = 16, kCalls = 10000;
  // Inputs prepared before counting.
  std::array<Pose, kVariants> poses{};
  std::array<LimbTargetList, kVariants> lists{};
  for (int v = 0; v < kVariants; ++v) {
    poses[static_cast<std::size_t>(v)] = random_body_pose(s, rng, 0.6f);
    for (const char* end : kLimbEnds) {
      const LimbChain c = chain_of(s, end);
      const Transform t = reachable_target(s, poses[static_cast<std::size_t>(v)], c, rng, 0.8f);
      REQUIRE(lists[static_cast<std::size_t>(v)].add(LimbTarget{c, t.translation, t.rotation, {}}) == Result::ok);
    }
  }
  std::array<Pose, kVariants> noisy{};
  for (int v = 0; v < kVariants; ++v) noisy[static_cast<std::size_t>(v)] = random_body_pose(s, rng, 0.3f);
  Pose work = poses[0];
  Pose filtered;
  World world{};
  std::array<TwoBoneIkReport, kMaxSensors> reports{};
  TemporalFilter filter;
  int failures = 0;
  float checksum = 0.0f;

  Eigen::internal::set_is_malloc_allowed(false);
  test::start_counting_allocations();
  const double t0 = thread_cpu_us();
  for (int call = 0; call < kCalls; ++call) {
    const auto v = static_cast<std::size_t>(call % kVariants);
    work = poses[v];
    const MultiLimbIkJob job{&s, &work, &lists[v], world, false, reports};
    if (job.run() != Result::ok) ++failures;
    checksum += work.local_rotations[5].w();
  }
  const double t1 = thread_cpu_us();
  for (int call = 0; call < kCalls; ++call) {
    const auto v = static_cast<std::size_t>(call % kVariants);
    if (filter.run(noisy[v], &filtered) != Result::ok) ++failures;
    checksum += filtered.local_rotations[7].w();
  }
  const double t2 = thread_cpu_us();
  const long allocations = test::stop_counting_allocations();
  Eigen::internal::set_is_malloc_allowed(true);

  CHECK(failures == 0);
  CHECK(allocations == 0);
  CHECK(std::isfinite(checksum));
  const double us_ik = (t1 - t0) / kCalls;
  const double us_filter = (t2 - t1) / kCalls;
  MESSAGE("allocations during " << kCalls << " calls of each job: " << allocations);
  MESSAGE("multi-limb IK, 4 limbs, 43-joint skeleton, FK and the input pose copy included: "
          << us_ik << " us/call (thread CPU time)");
  MESSAGE("temporal filter, 43-joint pose: " << us_filter << " us/call (thread CPU time)");
  // Sanity: an operator new and a malloc while counting are seen.
  CHECK(test::count_probe_allocations() == 2);
}
