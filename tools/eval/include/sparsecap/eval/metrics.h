// Accuracy metrics of docs/evaluation (shared/docs/evaluation.md): joint position, rotation,
// end-effector, smoothness and foot-skate errors of a reconstructed take against ground truth.
// Host-side; allocates freely.
#pragma once

#include <string>
#include <vector>

#include "sparsecap/core/pose.h"
#include "sparsecap/core/skeleton.h"

namespace sparsecap::eval {

/// One frame of a take: world position and local rotation of every joint.
struct FrameJoints {
  std::vector<Vec3> world_positions;
  std::vector<Quat> local_rotations;
};

/// The joints a metric averages over.
struct MetricJoints {
  /// Joints of MPJPE, MPJPE-rr, rot, MPJRE and jitter (the 19 body joints on cmu-daz).
  std::vector<JointIndex> body;
  /// Joints carrying sensors whose position error is EE (hands and ankles).
  std::vector<JointIndex> end_effectors;
  /// Foot joints of the skate metric (the ankles).
  std::vector<JointIndex> feet;
  JointIndex root = 0;
  /// The head ("head" or "Head" in its name), or kNoJoint. Ground-truth frames whose local head
  /// rotation exceeds max_truth_head_rotation_rad are capture faults (shared/mocap/README.md:
  /// the head turned ~180 degrees in salsa_06 and 39 % of salsa_07): they are left out of the
  /// per-frame pose metrics (MPJPE, rot, MPJRE, EE), and counted. Jitter, lag and skate, which
  /// need consecutive frames, keep them.
  JointIndex head = kNoJoint;
  float max_truth_head_rotation_rad = 2.0943951f;  // 120 degrees, as the bake drops them
};

/// The 19 body joints of evaluation.md when the skeleton has the cmu-daz names; the 19 its
/// family's humanoid bone map names (platform/humanoid_bone_map.h: cmu-iclone, cmu-hahne) when
/// it has them all; otherwise every joint that is neither a finger, toe, eye nor face bone. end_effectors and feet come
/// from the given sensor joints (every sensor joint except the root; feet are those whose name holds "Foot", "Ankle" or
/// "foot").
MetricJoints default_metric_joints(const Skeleton& skeleton, const std::vector<JointIndex>& sensor_joints);

/// Foot-plant thresholds of the skate metric: a foot is planted in a ground-truth frame when its
/// height is below the take's lowest foot height plus height_margin_m and its horizontal speed
/// is below speed_mps.
struct SkateThresholds {
  float height_margin_m = 0.03f;
  float speed_mps = 0.3f;
};

struct Metrics {
  double mpjpe_cm = 0, mpjpe_rr_cm = 0, rot_deg = 0, mpjre_deg = 0, ee_cm = 0;
  double jitter = 0, jitter_gt = 0;  ///< m/s^3
  double skate_cms = 0;              ///< cm/s
  /// Delay of the reconstruction behind the ground truth, frames (best least-squares shift of
  /// the body joints' positions; see metrics.cpp).
  double lag_frames = 0;
  /// Delay of the end effectors (hands, ankles) behind the ground truth, frames: the peak of
  /// the normalised cross-correlation of their velocity tracks (see metrics.cpp).
  double ee_lag_frames = 0;
  std::size_t frames = 0;
  /// Frames left out of the pose metrics as corrupt ground truth (MetricJoints::head).
  std::size_t corrupt_frames = 0;
  /// Per joint of MetricJoints::body, in its order: mean rotation error (deg) and mean
  /// position error (cm). Where the error lives.
  std::vector<double> joint_rot_deg, joint_position_cm;
};

/// Running sums, so per-clip metrics can be pooled into an overall row frame-weighted.
struct MetricAccumulator {
  double position_error = 0, position_error_rr = 0, rotation_error = 0, mpjre = 0, ee_error = 0;
  std::size_t position_count = 0, rotation_count = 0, mpjre_count = 0, ee_count = 0;
  double jitter = 0, jitter_gt = 0;
  std::size_t jitter_count = 0;
  double lag_frames = 0;     ///< sum of per-take lag times the take's frames
  double ee_lag_frames = 0;  ///< the same for the end-effector lag
  std::size_t lag_weight = 0;
  double skate = 0;
  std::size_t skate_count = 0;
  std::size_t frames = 0;
  std::size_t corrupt_frames = 0;
  std::vector<double> joint_rotation_error, joint_position_error;  ///< per body joint, summed over frames
  std::size_t joint_frames = 0;

  /// Adds a take: predicted and ground-truth frames (equal counts) at fps.
  void add_take(const std::vector<FrameJoints>& predicted, const std::vector<FrameJoints>& truth,
                const MetricJoints& joints, double fps, const SkateThresholds& skate = {});
  /// Adds another accumulator's sums.
  void merge(const MetricAccumulator& other);
  Metrics result() const;
};

}  // namespace sparsecap::eval
