// Conversion between BVH clips (file units, degrees, channels) and core skeletons and poses
// (metres, radians, local transforms), plus the unit factors of the shared data.
//
// A joint's local rotation is the product of its rotation channels in listed order:
// "Zrotation Xrotation Yrotation" is R = Rz * Rx * Ry (EulerOrder::kZXY). A joint listing fewer
// than three rotations uses the listed axes first and the missing ones (angle 0) after. Its
// local translation is (OFFSET + position channels) * metres_per_unit, position channels
// wherever they stand among the rotations.
#pragma once

#include <optional>
#include <span>
#include <string_view>
#include <vector>

#include "sparsecap/core/math.h"
#include "sparsecap/core/pose.h"
#include "sparsecap/core/result.h"
#include "sparsecap/core/skeleton.h"
#include "sparsecap/tools/bvh.h"

namespace sparsecap::tools {

/// Metres per file unit of the cmu-daz and cmu-iclone files (centimetres).
inline constexpr float kMetresPerCentimetre = 0.01f;
/// Metres per CMU unit (cmu-hahne files and CMU's ASF/AMC): 1 unit = 0.0564 m.
inline constexpr float kMetresPerCmuUnit = 0.0564f;

/// Metres per unit guessed from a file or manifest path: kMetresPerCmuUnit when a path
/// component is "cmu-hahne", kMetresPerCentimetre otherwise (every other shared family is cm).
float guess_metres_per_unit(std::string_view path);

/// Metres per unit named by text: "m", "cm", "mm", "in" (inch), "cmu" (0.0564), or a positive
/// finite number; nullopt for anything else.
std::optional<float> parse_metres_per_unit(std::string_view text);

/// Euler order of a joint's rotation channels: the listed rotation axes in order, then the
/// unlisted ones in X, Y, Z order; position channels are ignored. Never fails.
EulerOrder bvh_rotation_order(std::span<const BvhChannel> channels);

/// Builds the core skeleton of a clip (same joints, same order; offsets and End Sites times
/// metres_per_unit). Fails with invalid_argument for metres_per_unit not positive and finite or
/// a clip whose hierarchy is malformed (no joints, a parent not preceding its child, a name
/// the skeleton refuses), capacity_exceeded past kMaxJoints or kMaxJointNameLength.
[[nodiscard]] Result bvh_to_skeleton(const BvhClip& clip, float metres_per_unit, Skeleton& out_skeleton);

/// The local pose of one row of channel values (values.size() == clip.channel_count()).
/// Fails with invalid_argument for a wrong value count, metres_per_unit not positive and
/// finite, or a joint listing a channel twice or more than six; capacity_exceeded past
/// kMaxJoints.
[[nodiscard]] Result bvh_values_to_pose(const BvhClip& clip, std::span<const float> values, float metres_per_unit,
                                        Pose& out_pose);

/// bvh_values_to_pose of clip frame f; fails also with invalid_argument for f outside
/// [0, frame_count) or motion not sized frame_count * channel_count().
[[nodiscard]] Result bvh_frame_to_pose(const BvhClip& clip, int frame, float metres_per_unit, Pose& out_pose);

/// Channels of one exported joint, in file order.
using BvhChannelList = std::vector<BvhChannel>;

/// The default export layout, indexed by skeleton joint: the root gets "Xposition Yposition
/// Zposition Zrotation Xrotation Yrotation", every other joint "Zrotation Xrotation Yrotation".
std::vector<BvhChannelList> default_bvh_channel_layout(const Skeleton& skeleton);

/// Builds a clip for writing from a skeleton and poses. channels_per_joint is indexed by
/// skeleton joint; rotations become Euler angles (degrees) in each joint's channel order,
/// translations become position channels (translation / metres_per_unit - OFFSET) where the
/// joint has them. What a joint's channels cannot express (a translation away from the rest
/// offset without position channels, a rotation about an unlisted axis) is lost. The clip's
/// joints are the skeleton's in depth-first order (children in index order), which is the
/// skeleton's own order whenever it came from a BVH file; End Sites exactly where the skeleton
/// has them (platform/bvh_writer.h). Fails with invalid_argument for a
/// layout of the wrong size or with a channel twice or more than six on a joint, a pose whose
/// joint count differs, metres_per_unit or frame_time_s not positive and finite, or more than
/// kMaxBvhFrameCount poses.
[[nodiscard]] Result bvh_from_poses(const Skeleton& skeleton, std::span<const BvhChannelList> channels_per_joint,
                                    float metres_per_unit, double frame_time_s, std::span<const Pose> poses,
                                    BvhClip& out_clip);

}  // namespace sparsecap::tools
