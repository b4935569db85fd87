// Compile-time bounds of the runtime. Every variable count in core has one, so worst cases are
// known at build time and every buffer can be sized once.
#pragma once

#include <cstddef>

namespace sparsecap {

/// Most joints a skeleton may have (the cmu-iclone family has 101).
inline constexpr int kMaxJoints = 128;
/// Longest joint name, in bytes, without the terminating zero.
inline constexpr int kMaxJointNameLength = 63;
/// Most trackers one reconstruction uses.
inline constexpr int kMaxSensors = 6;
/// Most neighbours one k-nearest-neighbour query returns.
inline constexpr int kMaxNeighbours = 32;
/// Most training pairs of one frame's local regression: the neighbours of this frame and of the
/// previous one, duplicates removed.
inline constexpr int kMaxTrainingSamples = 2 * kMaxNeighbours;
/// Longest regression input: position and quaternion of each sensor (7 numbers per sensor).
inline constexpr int kMaxRegressionInput = 7 * kMaxSensors;
/// Longest regression output: one quaternion per joint.
inline constexpr int kMaxRegressionOutput = 4 * kMaxJoints;

}  // namespace sparsecap
