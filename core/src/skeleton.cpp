#include "sparsecap/core/skeleton.h"

#include <algorithm>

namespace sparsecap {

Result Skeleton::add_joint(std::string_view name, JointIndex parent, const Vec3& rest_offset, JointIndex* out_index) {
  if (joint_count_ >= kMaxJoints) return Result::capacity_exceeded;
  if (name.size() > static_cast<std::size_t>(kMaxJointNameLength)) return Result::capacity_exceeded;
  if (name.empty() || find(name) != kNoJoint) return Result::invalid_argument;
  if (joint_count_ == 0 ? parent != kNoJoint : (parent < 0 || parent >= joint_count_)) {
    return Result::bad_hierarchy;
  }
  const auto j = static_cast<std::size_t>(joint_count_);
  parents_[j] = parent;
  names_[j].fill('\0');
  std::copy(name.begin(), name.end(), names_[j].begin());
  rest_offsets_[j] = rest_offset;
  end_sites_[j] = Vec3::Zero();
  has_end_site_[j] = false;
  if (out_index != nullptr) *out_index = static_cast<JointIndex>(joint_count_);
  ++joint_count_;
  return Result::ok;
}

Result Skeleton::set_end_site(JointIndex j, const Vec3& end_offset) {
  if (j < 0 || j >= joint_count_) return Result::invalid_argument;
  end_sites_[static_cast<std::size_t>(j)] = end_offset;
  has_end_site_[static_cast<std::size_t>(j)] = true;
  return Result::ok;
}

JointIndex Skeleton::find(std::string_view name) const {
  for (int j = 0; j < joint_count_; ++j) {
    if (name == names_[static_cast<std::size_t>(j)].data()) return static_cast<JointIndex>(j);
  }
  return kNoJoint;
}

int Skeleton::child_count(JointIndex j) const {
  int n = 0;
  for (int c = 0; c < joint_count_; ++c) n += parents_[static_cast<std::size_t>(c)] == j ? 1 : 0;
  return n;
}

bool Skeleton::same_structure(const Skeleton& other, float tolerance_m) const {
  if (joint_count_ != other.joint_count_) return false;
  for (int j = 0; j < joint_count_; ++j) {
    const auto i = static_cast<std::size_t>(j);
    if (parents_[i] != other.parents_[i] || names_[i] != other.names_[i]) return false;
    if ((rest_offsets_[i] - other.rest_offsets_[i]).cwiseAbs().maxCoeff() > tolerance_m) return false;
    if (has_end_site_[i] != other.has_end_site_[i]) return false;
    if (has_end_site_[i] && (end_sites_[i] - other.end_sites_[i]).cwiseAbs().maxCoeff() > tolerance_m) {
      return false;
    }
  }
  return true;
}

void Skeleton::scale(float factor) {
  for (int j = 0; j < joint_count_; ++j) {
    rest_offsets_[static_cast<std::size_t>(j)] *= factor;
    end_sites_[static_cast<std::size_t>(j)] *= factor;
  }
}

}  // namespace sparsecap
