// A skeleton pose in local (parent-relative) terms, fixed capacity, stored by value.
#pragma once

#include <array>

#include "sparsecap/core/limits.h"
#include "sparsecap/core/math.h"
#include "sparsecap/core/skeleton.h"

namespace sparsecap {

/// Local transform of every joint: joint j's frame expressed in its parent's frame
/// (T_parent_j), the root's in the world frame. Translations include the rest offset, so a
/// joint without translation channels has translation == skeleton.rest_offset(j).
struct Pose {
  int joint_count = 0;
  std::array<Quat, kMaxJoints> local_rotations;
  std::array<Vec3, kMaxJoints> local_translations;

  /// The skeleton's rest pose: identity rotations, rest offsets as translations.
  static Pose rest(const Skeleton& skeleton);

  Transform local(JointIndex j) const {
    const auto i = static_cast<std::size_t>(j);
    return {local_rotations[i], local_translations[i]};
  }
};

}  // namespace sparsecap
