#include "sparsecap/bake/calibration_tpose.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <vector>

namespace sparsecap::bake {
namespace {

std::vector<Transform> world_transforms(const Skeleton& skeleton, const Pose& pose) {
  std::vector<Transform> world(static_cast<std::size_t>(skeleton.joint_count()));
  for (JointIndex j = 0; j < skeleton.joint_count(); ++j) {
    const Transform local = pose.local(j);
    const JointIndex p = skeleton.parent(j);
    world[static_cast<std::size_t>(j)] = p < 0 ? local : world[static_cast<std::size_t>(p)] * local;
  }
  return world;
}

bool is_ancestor(const Skeleton& skeleton, JointIndex ancestor, JointIndex j) {
  for (; j != kNoJoint; j = skeleton.parent(j)) {
    if (j == ancestor) return true;
  }
  return false;
}

bool name_contains(std::string_view name, std::string_view part) {
  std::string lower(name);
  std::transform(lower.begin(), lower.end(), lower.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return lower.find(part) != std::string::npos;
}

// The direction of joint j's bone in its own frame: toward the child on the way to `toward`
// (when j is its ancestor), else the longest child's offset, else the End Site; zero for none.
Vec3 bone_direction(const Skeleton& skeleton, JointIndex j, JointIndex toward) {
  Vec3 best = Vec3::Zero();
  for (JointIndex c = j + 1; c < skeleton.joint_count(); ++c) {
    if (skeleton.parent(c) != j) continue;
    const Vec3& offset = skeleton.rest_offset(c);
    if (toward != kNoJoint && is_ancestor(skeleton, c, toward)) return offset;
    if (offset.norm() > best.norm()) best = offset;
  }
  if (best.norm() < 1e-6f && skeleton.has_end_site(j)) best = skeleton.end_site_offset(j);
  return best;
}

// The first child of j (or deeper descendant) whose name contains "thumb", or kNoJoint.
JointIndex find_thumb(const Skeleton& skeleton, JointIndex hand) {
  for (JointIndex c = hand + 1; c < skeleton.joint_count(); ++c) {
    if (is_ancestor(skeleton, hand, c) && name_contains(skeleton.name(c), "thumb")) return c;
  }
  return kNoJoint;
}

// The turn that points the world direction `bone` along `target` (both unit): the least
// rotation, except for a bone pointing more than 120 degrees away from its target. Near 180
// degrees the least rotation's axis, and so the bone's twist, is left to the rest offsets'
// rounding (cmu-iclone's legs point up at rest: the thighs came out turned 150-155 degrees about
// themselves, knees and toes backward, against its clips). Such a bone first turns about the
// forward axis (+Z: in the frontal plane, through the side, so that its front stays in front),
// by the angle between the two directions seen from the front, and then by the least rotation
// that remains.
Quat turn_onto(const Vec3& bone, const Vec3& target) {
  if (bone.dot(target) > -0.5f) return Quat::FromTwoVectors(bone, target);
  const float cross = bone.x() * target.y() - bone.y() * target.x();
  const float dot = bone.x() * target.x() + bone.y() * target.y();
  const Quat frontal(Eigen::AngleAxisf(std::atan2(cross, dot), Vec3::UnitZ()));
  return (Quat::FromTwoVectors(frontal * bone, target) * frontal).normalized();
}

float elevation_deg(const Vec3& d) {
  return radians_to_degrees(std::asin(std::clamp(d.normalized().y(), -1.0f, 1.0f)));
}

}  // namespace

bool LimbJoints::complete(const Skeleton& skeleton) const {
  for (JointIndex j : {pelvis, lhand, rhand, lfoot, rfoot, head}) {
    if (j == kNoJoint || j >= skeleton.joint_count()) return false;
  }
  for (JointIndex j : {lhand, rhand, lfoot, rfoot}) {
    if (skeleton.parent(j) == kNoJoint || skeleton.parent(skeleton.parent(j)) == kNoJoint) return false;
  }
  return true;
}

const char* to_string(TPoseSource source) {
  switch (source) {
    case TPoseSource::kClipFrame: return "a clip's T-pose frame";
    case TPoseSource::kGivenFrame: return "the frame given with --tpose-from";
    case TPoseSource::kRestPose: return "the skeleton's rest pose (a T-pose)";
    case TPoseSource::kSynthesised: return "synthesised from the skeleton (arms horizontal, palms down, legs straight)";
  }
  return "?";
}

bool is_tpose(const Skeleton& skeleton, const Pose& pose, const LimbJoints& limbs, const TPoseTolerance& tolerance,
              std::string* why) {
  const auto fail = [&](const std::string& text) {
    if (why != nullptr) *why = text;
    return false;
  };
  if (!limbs.complete(skeleton) || pose.joint_count != skeleton.joint_count()) return fail("the limbs are not known");
  const std::vector<Transform> world = world_transforms(skeleton, pose);
  const auto at = [&](JointIndex j) { return world[static_cast<std::size_t>(j)].translation; };
  const Vec3 centre = at(limbs.pelvis);
  for (JointIndex hand : {limbs.lhand, limbs.rhand}) {
    const JointIndex elbow = skeleton.parent(hand), shoulder = skeleton.parent(elbow);
    const Vec3 upper = at(elbow) - at(shoulder), fore = at(hand) - at(elbow);
    for (const Vec3& segment : {upper, fore}) {
      if (segment.norm() < 1e-4f) return fail(std::string(skeleton.name(hand)) + ": an arm bone has no length");
      if (std::abs(elevation_deg(segment)) > tolerance.arm_elevation_deg) {
        return fail(std::string(skeleton.name(hand)) + ": arm " + std::to_string(elevation_deg(segment)) +
                    " degrees from horizontal");
      }
    }
    const auto out = [&](JointIndex j) { return std::abs(at(j).x() - centre.x()); };
    if (!(out(hand) > out(elbow) && out(elbow) > out(shoulder))) {
      return fail(std::string(skeleton.name(hand)) + ": the arm does not point sideways");
    }
  }
  for (JointIndex foot : {limbs.lfoot, limbs.rfoot}) {
    const JointIndex knee = skeleton.parent(foot), hip = skeleton.parent(knee);
    for (const Vec3& segment : {Vec3(at(knee) - at(hip)), Vec3(at(foot) - at(knee))}) {
      if (segment.norm() < 1e-4f) return fail(std::string(skeleton.name(foot)) + ": a leg bone has no length");
      if (elevation_deg(segment) > -90.0f + tolerance.leg_vertical_deg) {
        return fail(std::string(skeleton.name(foot)) + ": leg " + std::to_string(90.0f + elevation_deg(segment)) +
                    " degrees from straight down");
      }
    }
  }
  return true;
}

namespace {

// Puts the root above the origin with the lowest joint on the floor.
void stand_on_floor(const Skeleton& skeleton, Pose& pose) {
  pose.local_translations[0] = Vec3::Zero();
  const std::vector<Transform> world = world_transforms(skeleton, pose);
  float lowest = 0.0f;
  for (const Transform& t : world) lowest = std::min(lowest, t.translation.y());
  pose.local_translations[0] = Vec3(0.0f, -lowest, 0.0f);
}

}  // namespace

Pose synthesise_tpose(const Skeleton& skeleton, const LimbJoints& limbs) {
  Pose pose = Pose::rest(skeleton);
  if (!limbs.complete(skeleton)) return pose;
  const auto n = static_cast<std::size_t>(skeleton.joint_count());
  // Target world direction of each joint's bone, and the joint the bone points toward.
  std::vector<Vec3> target(n, Vec3::Zero());
  std::vector<JointIndex> toward(n, kNoJoint);
  const auto set = [&](JointIndex j, const Vec3& direction, JointIndex end) {
    if (j <= 0) return;  // the root is turned separately
    target[static_cast<std::size_t>(j)] = direction.normalized();
    toward[static_cast<std::size_t>(j)] = end;
  };
  for (JointIndex j = skeleton.parent(limbs.head); j != kNoJoint; j = skeleton.parent(j))
    set(j, Vec3::UnitY(), limbs.head);
  set(limbs.head, Vec3::UnitY(), kNoJoint);
  for (const auto& [foot, unused] : {std::pair{limbs.lfoot, 0}, std::pair{limbs.rfoot, 0}}) {
    (void)unused;
    const JointIndex knee = skeleton.parent(foot), hip = skeleton.parent(knee);
    set(hip, -Vec3::UnitY(), foot);
    set(knee, -Vec3::UnitY(), foot);
    set(foot, Vec3(0.0f, -0.5f, 0.866f), kNoJoint);
  }
  for (const auto& [hand, side] : {std::pair{limbs.lhand, 1.0f}, std::pair{limbs.rhand, -1.0f}}) {
    const JointIndex elbow = skeleton.parent(hand), shoulder = skeleton.parent(elbow);
    const JointIndex collar = skeleton.parent(shoulder);
    const Vec3 sideways(side, 0.0f, 0.0f);
    // A collar is the shoulder's parent unless that is on the spine (it then points up).
    if (collar > 0 && target[static_cast<std::size_t>(collar)].isZero()) set(collar, sideways, hand);
    set(shoulder, sideways, hand);
    set(elbow, sideways, hand);
    set(hand, sideways, kNoJoint);
  }

  // The root: the hips' left-right axis (left hip minus right hip) onto +X, then the least
  // rotation about +X that stands the spine up.
  {
    const std::vector<Transform> rest = world_transforms(skeleton, pose);
    const auto at = [&](JointIndex j) { return rest[static_cast<std::size_t>(j)].translation; };
    const JointIndex lhip = skeleton.parent(skeleton.parent(limbs.lfoot));
    const JointIndex rhip = skeleton.parent(skeleton.parent(limbs.rfoot));
    Vec3 lateral = at(lhip) - at(rhip);
    Quat root = Quat::Identity();
    if (lateral.norm() > 1e-5f) root = Quat::FromTwoVectors(lateral.normalized(), Vec3::UnitX());
    Vec3 spine = root * (at(limbs.head) - at(0));
    spine.x() = 0.0f;
    if (spine.norm() > 1e-5f) {
      const float angle = std::atan2(spine.z(), spine.y());  // about +X, z toward y
      root = (Eigen::AngleAxisf(angle, Vec3::UnitX()) * root).normalized();
    }
    pose.local_rotations[0] = root;
  }

  std::vector<Quat> world(n, Quat::Identity());
  world[0] = pose.local_rotations[0];
  for (JointIndex j = 1; j < skeleton.joint_count(); ++j) {
    const auto k = static_cast<std::size_t>(j);
    const Quat parent = world[static_cast<std::size_t>(skeleton.parent(j))];
    Quat w = parent * pose.local_rotations[k];
    if (!target[k].isZero()) {
      const Vec3 bone = bone_direction(skeleton, j, toward[k]);
      if (bone.norm() > 1e-6f) {
        w = (turn_onto(w * bone.normalized(), target[k]) * w).normalized();
        const bool is_hand = j == limbs.lhand || j == limbs.rhand;
        if (const JointIndex thumb = is_hand ? find_thumb(skeleton, j) : kNoJoint; thumb != kNoJoint) {
          // Palm down: turn about the arm until the thumb's side points forward (+Z).
          JointIndex first = thumb;
          while (skeleton.parent(first) != j) first = skeleton.parent(first);
          Vec3 t = w * skeleton.rest_offset(first);
          t -= t.dot(target[k]) * target[k];
          if (t.norm() > 1e-6f) {
            const Vec3 a = t.normalized();
            const float angle = std::atan2(target[k].dot(a.cross(Vec3::UnitZ())), a.dot(Vec3::UnitZ()));
            w = (Eigen::AngleAxisf(angle, target[k]) * w).normalized();
          }
        }
      }
    }
    world[k] = w;
    pose.local_rotations[k] = (parent.conjugate() * w).normalized();
  }
  stand_on_floor(skeleton, pose);
  return pose;
}

Pose skeleton_tpose(const Skeleton& skeleton, const LimbJoints& limbs, TPoseSource* out_source) {
  Pose rest = Pose::rest(skeleton);
  if (is_tpose(skeleton, rest, limbs)) {
    stand_on_floor(skeleton, rest);
    if (out_source != nullptr) *out_source = TPoseSource::kRestPose;
    return rest;
  }
  if (out_source != nullptr) *out_source = TPoseSource::kSynthesised;
  return synthesise_tpose(skeleton, limbs);
}

}  // namespace sparsecap::bake
