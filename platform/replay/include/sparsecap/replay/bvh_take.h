// A reconstructed take written as a BVH file in one go, once every pose is known (`sparsecap
// replay`; the live daemon streams its take through live::BvhRecorder instead). The file: the
// skeleton's joints in depth-first order (children in index order); the root's channels
// "Xposition Yposition Zposition Zrotation Xrotation Yrotation", every other joint's "Zrotation
// Xrotation Yrotation"; an End Site where the skeleton has one; centimetres and degrees; one
// frame line per pose; every number the shortest decimal that reads back as exactly the value.
// These are the bytes tools/bvh's write_bvh_file writes for bvh_from_poses(skeleton,
// default_bvh_channel_layout(skeleton), kMetresPerCentimetre, ...) (tests/test_bvh.cpp holds
// the two to it). Allocates (the text), never throws.
#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>
#include <span>

#include "sparsecap/core/pose.h"
#include "sparsecap/core/skeleton.h"
#include "sparsecap/platform/text_error.h"

namespace sparsecap::replay {

/// The most frames a take holds (tools/bvh's kMaxBvhFrameCount, what its reader accepts).
inline constexpr std::int64_t kMaxBvhTakeFrames = 10'000'000;

/// Writes (replaces) the take at path: poses of skeleton, frame_time_s apart. Fails with a
/// line-0 TextError, writing nothing, when the skeleton has no joints or a joint whose name is
/// not one word (no spaces or control characters, not a lone brace), a pose's joint count
/// differs from the skeleton's, frame_time_s is not positive and finite, there are more than
/// kMaxBvhTakeFrames poses, or a value is not finite ("frame F channel C is not finite"); or
/// when the file cannot be created or written (it may then hold part of the take).
std::optional<platform::TextError> write_bvh_take(const std::filesystem::path& path, const Skeleton& skeleton,
                                                  double frame_time_s, std::span<const Pose> poses);

}  // namespace sparsecap::replay
