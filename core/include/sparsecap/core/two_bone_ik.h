// Analytic two-bone inverse kinematics (paper 5.3, last step): after the temporal filter, each
// limb that carries a tracker is bent so that its end joint (wrist, ankle) lands on the tracker
// in world position and orientation. Jobs in ozz style: inputs and in/out spans owned by the
// caller, validate() then run(), nothing allocated, nothing thrown.
//
// A chain is three joints root -> mid -> end (lShldr -> lForeArm -> lHand, lThigh -> lShin ->
// lFoot). mid must descend from root and end from mid; joints in between (twist joints) keep
// their local rotations and ride along rigidly. The job rotates the root about its own origin
// and the mid joint about a hinge, so the root joint's position and both bone lengths
// |mid - root| and |end - mid| never change; then it sets the end joint's local rotation so its
// world rotation equals the target's.
//
// Steps of run(), all in world space (A = root, B = mid, C = end, T = target):
//   1. reach: d = |T - A|, limited to [max(|l1 - l2|, 1e-3 (l1 + l2)), max_reach (l1 + l2)],
//      with an optional soft approach to the upper limit;
//   2. pole: the unit direction n, perpendicular to the root-target axis, on which side the
//      mid joint must end up (the swivel source, else the fallbacks listed at SwivelSource);
//   3. hinge: rotate the mid joint about its current bend axis (B - A) x (C - B) until
//      |C - A| == d; a straight chain takes the axis from n;
//   4. aim: rotate the root by the shortest arc that points A -> C at T;
//   5. swivel: rotate the root about the root-target axis until the mid joint lies on the n side;
//   6. orientation: local rotation of the end joint = (new world rotation of its parent)^-1 *
//      target rotation (skipped in position-only mode).
#pragma once

#include <array>
#include <cstdint>
#include <span>
#include <string_view>

#include "sparsecap/core/limits.h"
#include "sparsecap/core/math.h"
#include "sparsecap/core/pose.h"
#include "sparsecap/core/result.h"
#include "sparsecap/core/skeleton.h"

namespace sparsecap {

/// Three joints of one limb: the chain's root (shoulder, hip), its mid joint (elbow, knee) and
/// its end joint (wrist, ankle). mid descends from root, end from mid.
struct LimbChain {
  JointIndex root = kNoJoint;
  JointIndex mid = kNoJoint;
  JointIndex end = kNoJoint;
};

/// The chain whose end is `end`, mid its parent and root its grandparent. invalid_argument for
/// an index out of range, bad_hierarchy when end has no parent or grandparent.
Result limb_chain_from_end(const Skeleton& skeleton, JointIndex end, LimbChain* out_chain);
/// The same for the joint named end_name; not_found when the skeleton has no such joint.
Result limb_chain_from_end(const Skeleton& skeleton, std::string_view end_name, LimbChain* out_chain);

/// True when the chain's joints exist in the skeleton and mid is a proper descendant of root
/// and end a proper descendant of mid.
bool is_valid_limb_chain(const Skeleton& skeleton, const LimbChain& chain);

/// Where the mid joint (elbow, knee) goes around the root-target axis.
///
/// When the chosen source gives no direction (the mid joint lies on the axis, a pole on the
/// axis), the job falls back, in this order, to: the current side of the mid joint (for the pole
/// sources); the side implied by the current bend axis; options.fallback_pole_in_parent; the
/// side on which the chain bends in its rest pose; and finally a fixed axis perpendicular to the
/// root-target axis. TwoBoneIkReport::used_fallback_pole says when that happened.
enum class SwivelSource : std::uint8_t {
  kKeepCurrent = 0,    ///< the mid joint's current side of the root-target axis (default)
  kPoleDirection = 1,  ///< options.pole is a world direction: the mid joint goes to that side
  kPolePoint = 2,      ///< options.pole is a world point: the mid joint goes to its side
};

struct TwoBoneIkOptions {
  /// Largest root-to-end distance, as a fraction of the chain's full length l1 + l2, in (0, 1].
  /// Below 1 the chain never snaps straight, so its bend plane (the swivel) stays defined.
  float max_reach = 0.999f;
  /// Soft reach: from this fraction of l1 + l2 on, the used distance approaches max_reach
  /// asymptotically (s + (m - s)(1 - exp(-(d - s) / (m - s))), slope 1 at s) instead of
  /// stopping dead; targets in that band are then not met exactly. >= max_reach disables it.
  float soften_start = 1.0f;
  SwivelSource swivel = SwivelSource::kKeepCurrent;
  /// World direction (kPoleDirection) or world point (kPolePoint); ignored by kKeepCurrent.
  Vec3 pole = Vec3::Zero();
  /// Direction, in the frame of the root joint's parent (the world frame for a skeleton root),
  /// of the side of the root-target axis the mid joint goes to when neither the swivel source
  /// nor the current pose defines one (a straight chain aimed along itself): the elbow's or
  /// knee's usual side. Zero: use the later fallbacks.
  Vec3 fallback_pole_in_parent = Vec3::Zero();
  /// Meet the position only; the end joint keeps its local rotation.
  bool position_only = false;
  /// TwoBoneIkReport::reached is set when the end joint ends up this close to the target, m.
  float reached_tolerance_m = 1e-4f;
};

/// What one solve did.
struct TwoBoneIkReport {
  bool reached = false;             ///< the end joint lies within reached_tolerance_m of the target
  bool clamped = false;             ///< the target distance was limited (too far, too near, soft band)
  bool used_fallback_pole = false;  ///< the swivel source was degenerate (see SwivelSource)
  float target_distance_m = 0.0f;   ///< |target - root| asked for
  float solved_distance_m = 0.0f;   ///< |end - root| used, after the reach limits
  float position_error_m = 0.0f;    ///< |end - target| after the solve
};

/// Bends one limb so that its end joint meets a target position and rotation in world space.
struct TwoBoneIkJob {
  const Skeleton* skeleton = nullptr;
  /// In/out: the local pose; the root, mid and end joints' local rotations are rewritten.
  Pose* pose = nullptr;
  LimbChain chain;
  /// In/out, at least skeleton->joint_count() elements: T_world_joint of every joint. On entry it
  /// must match *pose when world_is_current is true; otherwise run() fills it with forward
  /// kinematics first. On exit the root's subtree is updated, so it matches the new pose.
  std::span<Transform> world_from_joint;
  bool world_is_current = false;
  /// World position of the end joint's origin, metres.
  Vec3 target_position = Vec3::Zero();
  /// World rotation of the end joint (T_world_end's rotation); need not be normalised.
  Quat target_rotation = Quat::Identity();
  TwoBoneIkOptions options;
  /// Optional output.
  TwoBoneIkReport* out_report = nullptr;

  /// True when skeleton and pose are set and agree in joint count, the chain is valid, the span
  /// is large enough, the target is finite with a non-zero rotation and the options are in range.
  bool validate() const;
  /// Solves; invalid_argument when validate() is false (nothing is changed then).
  Result run() const;
};

/// One limb's target for MultiLimbIkJob.
struct LimbTarget {
  LimbChain chain;
  Vec3 position = Vec3::Zero();
  Quat rotation = Quat::Identity();
  TwoBoneIkOptions options;
};

/// At most kMaxSensors limb targets, stored by value.
struct LimbTargetList {
  int count = 0;
  std::array<LimbTarget, kMaxSensors> targets{};

  /// Appends a target; capacity_exceeded past kMaxSensors.
  Result add(const LimbTarget& target);
  std::span<const LimbTarget> view() const { return {targets.data(), static_cast<std::size_t>(count)}; }
};

/// Applies TwoBoneIkJob to several limbs (hands and ankles) in list order, with one forward
/// kinematics pass at the start. A limb whose chain lies under an earlier limb's root sees that
/// limb's result.
struct MultiLimbIkJob {
  const Skeleton* skeleton = nullptr;
  /// In/out: the local pose.
  Pose* pose = nullptr;
  const LimbTargetList* targets = nullptr;
  /// In/out, as TwoBoneIkJob::world_from_joint: matches the new pose on exit.
  std::span<Transform> world_from_joint;
  bool world_is_current = false;
  /// Optional output: empty, or at least targets->count elements, one report per target.
  std::span<TwoBoneIkReport> out_reports;

  /// True when every target's TwoBoneIkJob would validate and out_reports is empty or large
  /// enough.
  bool validate() const;
  /// Solves every limb; invalid_argument when validate() is false (nothing is changed then).
  Result run() const;
};

}  // namespace sparsecap
