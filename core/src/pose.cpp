#include "sparsecap/core/pose.h"

namespace sparsecap {

Pose Pose::rest(const Skeleton& skeleton) {
  Pose pose;
  pose.joint_count = skeleton.joint_count();
  for (int j = 0; j < pose.joint_count; ++j) {
    const auto i = static_cast<std::size_t>(j);
    pose.local_rotations[i] = Quat::Identity();
    pose.local_translations[i] = skeleton.rest_offset(static_cast<JointIndex>(j));
  }
  return pose;
}

}  // namespace sparsecap
