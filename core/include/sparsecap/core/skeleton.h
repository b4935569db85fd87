// A fixed-capacity joint hierarchy: names, parents and rest offsets of at most kMaxJoints
// joints, stored by value (no heap), parents always before their children.
#pragma once

#include <array>
#include <cstdint>
#include <string_view>

#include "sparsecap/core/limits.h"
#include "sparsecap/core/math.h"
#include "sparsecap/core/result.h"

namespace sparsecap {

/// Index of a joint in its skeleton; kNoJoint for "none" (the root's parent, a missing name).
using JointIndex = std::int16_t;
inline constexpr JointIndex kNoJoint = -1;

class Skeleton {
 public:
  /// Appends a joint. parent must be kNoJoint for the first joint (the root) and an existing
  /// index for every later one. rest_offset is the joint origin in the parent's frame, metres.
  /// Fails with capacity_exceeded past kMaxJoints or a name longer than kMaxJointNameLength,
  /// bad_hierarchy for a wrong parent, invalid_argument for an empty or duplicate name.
  Result add_joint(std::string_view name, JointIndex parent, const Vec3& rest_offset, JointIndex* out_index = nullptr);

  /// Gives joint j an End Site: a leaf point at end_offset in joint j's frame (metres).
  /// Fails with invalid_argument for a joint index out of range.
  Result set_end_site(JointIndex j, const Vec3& end_offset);

  int joint_count() const { return joint_count_; }
  JointIndex parent(JointIndex j) const { return parents_[static_cast<std::size_t>(j)]; }
  std::string_view name(JointIndex j) const { return names_[static_cast<std::size_t>(j)].data(); }
  const Vec3& rest_offset(JointIndex j) const { return rest_offsets_[static_cast<std::size_t>(j)]; }
  bool has_end_site(JointIndex j) const { return has_end_site_[static_cast<std::size_t>(j)]; }
  const Vec3& end_site_offset(JointIndex j) const { return end_sites_[static_cast<std::size_t>(j)]; }

  /// Index of the joint with this exact name, or kNoJoint.
  JointIndex find(std::string_view name) const;

  /// Number of children of joint j.
  int child_count(JointIndex j) const;

  /// True when both skeletons have the same joints, parents and (within tolerance_m) offsets.
  bool same_structure(const Skeleton& other, float tolerance_m = 1e-5f) const;

  /// Multiplies every rest offset and end-site offset by factor (unit conversion, body size).
  void scale(float factor);

 private:
  int joint_count_ = 0;
  std::array<JointIndex, kMaxJoints> parents_{};
  std::array<std::array<char, kMaxJointNameLength + 1>, kMaxJoints> names_{};
  std::array<Vec3, kMaxJoints> rest_offsets_{};
  std::array<Vec3, kMaxJoints> end_sites_{};
  std::array<bool, kMaxJoints> has_end_site_{};
};

}  // namespace sparsecap
