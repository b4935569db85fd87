// The calibration T-pose of a skeleton whose clips hold none (docs/retargeting.md, "The
// calibration T-pose"): the skeleton's rest pose when it is a T-pose, else one synthesised from the
// skeleton: arms horizontal and sideways, palms down, legs straight down, spine and head up,
// facing +Z with the character's left on +X. Host-side: allocates freely, never throws.
#pragma once

#include <cstdint>
#include <string>

#include "sparsecap/core/pose.h"
#include "sparsecap/core/skeleton.h"

namespace sparsecap::bake {

/// The end joints a T-pose is checked and built from (a sensor preset's pelvis, hand, ankle and
/// head joints). The elbow is the hand's parent, the shoulder the elbow's; the knee is the
/// ankle's parent, the hip the knee's.
struct LimbJoints {
  JointIndex pelvis = kNoJoint;
  JointIndex lhand = kNoJoint, rhand = kNoJoint;
  JointIndex lfoot = kNoJoint, rfoot = kNoJoint;
  JointIndex head = kNoJoint;
  /// True when every joint is set and hands and feet have a parent and a grandparent.
  bool complete(const Skeleton& skeleton) const;
};

/// Where a database's calibration T-pose came from; stored in the blob (INFO flags bits 1-2,
/// docs/blob-format.md) so that `inspect` can say it. kClipFrame is 0: today's bakes.
enum class TPoseSource : std::uint8_t {
  kClipFrame = 0,    ///< a clip's frame 0 (clips.tsv frame0_is_tpose, or `bake --tpose` files)
  kGivenFrame = 1,   ///< bake --tpose-from FILE.bvh:FRAME
  kRestPose = 2,     ///< the skeleton's rest pose, which is a T-pose
  kSynthesised = 3,  ///< synthesised from the skeleton (synthesise_tpose)
};
const char* to_string(TPoseSource source);

/// Tolerances of is_tpose, degrees.
struct TPoseTolerance {
  /// Upper arm and forearm within this of horizontal.
  float arm_elevation_deg = 10.0f;
  /// Thigh and shin within this of straight down (so also of each other: the leg straight).
  float leg_vertical_deg = 10.0f;
};

/// True when pose (of skeleton) is a T-pose: each upper arm and forearm within the tolerance of
/// horizontal and pointing away from the body (hand farther out sideways than the elbow, elbow
/// than the shoulder), each thigh and shin within the tolerance of straight down. why (may be
/// null) receives the first failed test. False when limbs is incomplete.
bool is_tpose(const Skeleton& skeleton, const Pose& pose, const LimbJoints& limbs, const TPoseTolerance& tolerance = {},
              std::string* why = nullptr);

/// A T-pose of skeleton: the root turned so that the hips' left-right axis is +X and the spine
/// leans least from +Y; every joint on the path from the root to the head turned (least
/// rotation) so that its bone points up; thighs and shins straight down; feet forward and 30
/// degrees down; collars, upper arms, forearms and hands sideways (+X left, -X right), each hand
/// turned about the arm so that its thumb (a child whose name contains "thumb", any case) points
/// forward, i.e. the palm down; every other joint keeps its rest rotation. A bone's direction is
/// its child's rest offset toward the limb's end (or the longest child, or the End Site). A bone
/// pointing more than 120 degrees from its target (a leg pointing up at rest) first turns about
/// +Z (through the side, its front staying in front), then by the least rotation. The
/// root stands at the origin horizontally, its lowest joint on the floor (y = 0). Returns the rest
/// pose unchanged when limbs is incomplete.
Pose synthesise_tpose(const Skeleton& skeleton, const LimbJoints& limbs);

/// The rule of docs/retargeting.md for a skeleton without a T-pose frame: its rest pose (feet on the
/// floor) when is_tpose, else synthesise_tpose. out_source receives kRestPose or kSynthesised.
Pose skeleton_tpose(const Skeleton& skeleton, const LimbJoints& limbs, TPoseSource* out_source = nullptr);

}  // namespace sparsecap::bake
