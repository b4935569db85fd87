// Forward kinematics as a job (ozz style): caller-owned spans in, caller-owned spans out,
// Validate() before Run(), nothing allocated.
#pragma once

#include <span>

#include "sparsecap/core/pose.h"
#include "sparsecap/core/result.h"
#include "sparsecap/core/skeleton.h"

namespace sparsecap {

/// Computes every joint's global transform T_world_joint from a local pose.
struct ForwardKinematicsJob {
  const Skeleton* skeleton = nullptr;
  const Pose* pose = nullptr;
  /// Output, at least skeleton->joint_count() elements.
  std::span<Transform> out_world_from_joint;

  /// True when skeleton and pose are set, their joint counts agree and the output is large
  /// enough.
  bool validate() const;
  /// Fills out_world_from_joint; invalid_argument when validate() is false.
  Result run() const;
};

/// World position of joint j's End Site (or of the joint itself when it has none), given the
/// joint's global transform.
Vec3 end_site_position(const Skeleton& skeleton, JointIndex j, const Transform& world_from_joint);

}  // namespace sparsecap
