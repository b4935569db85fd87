#include "sparsecap/core/forward_kinematics.h"

namespace sparsecap {

bool ForwardKinematicsJob::validate() const {
  return skeleton != nullptr && pose != nullptr && pose->joint_count == skeleton->joint_count() &&
         out_world_from_joint.size() >= static_cast<std::size_t>(skeleton->joint_count());
}

Result ForwardKinematicsJob::run() const {
  if (!validate()) return Result::invalid_argument;
  // Parents precede children (Skeleton guarantees it), so one forward pass suffices.
  for (int j = 0; j < skeleton->joint_count(); ++j) {
    const auto joint = static_cast<JointIndex>(j);
    const JointIndex parent = skeleton->parent(joint);
    const Transform local = pose->local(joint);
    out_world_from_joint[static_cast<std::size_t>(j)] =
        parent == kNoJoint ? local : out_world_from_joint[static_cast<std::size_t>(parent)] * local;
  }
  return Result::ok;
}

Vec3 end_site_position(const Skeleton& skeleton, JointIndex j, const Transform& world_from_joint) {
  return skeleton.has_end_site(j) ? world_from_joint * skeleton.end_site_offset(j) : world_from_joint.translation;
}

}  // namespace sparsecap
