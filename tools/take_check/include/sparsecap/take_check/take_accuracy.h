// How close a live take is to the clip the trackers played (the IS-900 emulator's clip): both
// as joint positions in the pelvis frame (so the room placement and the facing do not matter),
// each take frame matched to the clip frame it shows by following the clip in time. For the
// demo (`sparsecap-tool take-accuracy`) and the daemon's tests. Host-side; allocates, throws
// std::runtime_error on unreadable files.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "sparsecap/core/pose.h"
#include "sparsecap/core/skeleton.h"

namespace sparsecap::take_check {

/// Joint positions of some joints (by index of a joint list) in the frame of the first joint.
using PelvisFramePositions = std::vector<Vec3>;

/// The joints compared: the VMC-mapped body joints (the 19 of evaluation.md on cmu-daz) of a
/// skeleton, parents first, each with the index (in this list) of its nearest listed ancestor.
struct BodyJoints {
  std::vector<std::string> bones;  ///< VMC HumanBodyBones names
  std::vector<JointIndex> joints;
  std::vector<int> parent;  ///< -1 for the first (the pelvis)
};
BodyJoints body_joints(const Skeleton& skeleton);

/// World transforms of the listed joints -> positions in the first one's frame.
PelvisFramePositions in_pelvis_frame(const std::vector<Transform>& world);
/// Forward kinematics of pose, then in_pelvis_frame of the listed joints.
PelvisFramePositions positions_of_pose(const Skeleton& skeleton, const BodyJoints& joints, const Pose& pose);

/// Mean per-joint distance (metres) of each received frame to the clip frame it shows: the
/// first is matched against every clip frame, each next one from 2 before to 6 after the
/// previous match (the clip loops). Also returns the matched clip frame of each.
std::vector<double> track_clip_errors(const std::vector<PelvisFramePositions>& clip,
                                      const std::vector<PelvisFramePositions>& received,
                                      std::vector<int>* out_matched_frames = nullptr);

/// Every frame of a BVH file (cmu-daz units, cm) as pelvis-frame positions of body_joints.
/// trust_frame_lines: read a take that may have been cut (docs/run.md).
std::vector<PelvisFramePositions> bvh_positions(const std::filesystem::path& path, bool trust_frame_lines);

struct TakeAccuracy {
  int frames = 0;
  int motion_frames = 0;            ///< matched past clip frame 10 (the T-pose hold and blend match frame 0)
  double median_m = 0, mean_m = 0;  ///< over all frames
  double motion_median_m = 0, motion_mean_m = 0;  ///< over motion frames
};
/// Summarises per-frame errors; matched: the clip frame of each.
TakeAccuracy summarize(const std::vector<double>& errors, const std::vector<int>& matched);

}  // namespace sparsecap::take_check
