// Whole-clip motion operations of the bake: resampling to the database rate, left/right
// mirroring, and detection of corrupt frames. Host-side: allocates freely.
#pragma once

#include <string>
#include <vector>

#include "sparsecap/core/pose.h"
#include "sparsecap/core/skeleton.h"

namespace sparsecap::bake {

/// Poses of a clip sampled at source_rate_hz, resampled at target_rate_hz while playing the clip
/// speed times as fast (speed 1: same motion; 1.25: 25 % faster). Rotations are slerped,
/// translations interpolated linearly. The result covers the source duration; an empty or
/// one-frame input comes back unchanged.
std::vector<Pose> resample(const std::vector<Pose>& poses, double source_rate_hz, double target_rate_hz,
                           double speed = 1.0);

/// For every joint, the joint that mirrors it across the character's sagittal plane (the
/// model frame's YZ plane): l/r, L/R, left/right and Left/Right prefixes and _L_/_R_ infixes
/// are swapped; joints without a twin map to themselves. Fails (empty result and a message in
/// out_error) when a twin's parent is not the twin of the joint's parent.
std::vector<JointIndex> mirror_map(const Skeleton& skeleton, std::string* out_error);

/// The pose mirrored across the YZ plane: joint j takes the mirrored local transform of its
/// twin, rotation (w, x, −y, −z) and translation (−x, y, z).
Pose mirror(const Pose& pose, const std::vector<JointIndex>& twins);

/// Index of the head joint ("head", "Head", "CC_Base_Head", case-insensitive), or kNoJoint.
JointIndex find_head_joint(const Skeleton& skeleton);

/// True when the pose's local head rotation exceeds max_angle_rad: the shared data has frames
/// with the head turned ~180 degrees by a capture fault, which poison a database.
bool head_is_flipped(const Pose& pose, JointIndex head, float max_angle_rad);

}  // namespace sparsecap::bake
