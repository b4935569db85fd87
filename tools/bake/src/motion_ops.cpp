#include "sparsecap/bake/motion_ops.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <string_view>

namespace sparsecap::bake {

std::vector<Pose> resample(const std::vector<Pose>& poses, double source_rate_hz, double target_rate_hz, double speed) {
  if (poses.size() < 2) return poses;
  const double duration_s = static_cast<double>(poses.size() - 1) / source_rate_hz;
  const double step_s = speed / target_rate_hz;
  const auto count = static_cast<std::size_t>(std::floor(duration_s / step_s + 1e-9)) + 1;
  std::vector<Pose> out(count);
  for (std::size_t i = 0; i < count; ++i) {
    const double source_index = static_cast<double>(i) * step_s * source_rate_hz;
    const auto a = std::min(static_cast<std::size_t>(source_index), poses.size() - 1);
    const std::size_t b = std::min(a + 1, poses.size() - 1);
    const auto alpha = static_cast<float>(source_index - static_cast<double>(a));
    const Pose& pa = poses[a];
    const Pose& pb = poses[b];
    Pose& p = out[i];
    p.joint_count = pa.joint_count;
    for (int j = 0; j < pa.joint_count; ++j) {
      const auto k = static_cast<std::size_t>(j);
      p.local_rotations[k] = pa.local_rotations[k].slerp(alpha, pb.local_rotations[k]).normalized();
      p.local_translations[k] = (1.0f - alpha) * pa.local_translations[k] + alpha * pb.local_translations[k];
    }
  }
  return out;
}

namespace {

std::string lower(std::string_view s) {
  std::string out(s);
  for (char& c : out) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

// Names the joint's mirror twin could have, most specific first; empty for a name without a
// side. Side markers: _L_/_R_ infixes, Left/Right and left/right anywhere, and one-letter
// l/r/L/R prefixes (lHand, LHipJoint, lhand).
std::vector<std::string> twin_candidates(std::string_view name) {
  static constexpr std::pair<std::string_view, std::string_view> kSwaps[] = {
      {"_L_", "_R_"}, {"_R_", "_L_"}, {"Left", "Right"}, {"Right", "Left"}, {"left", "right"}, {"right", "left"}};
  std::vector<std::string> out;
  for (const auto& [from, to] : kSwaps) {
    const auto at = name.find(from);
    if (at != std::string_view::npos) {
      out.push_back(std::string(name.substr(0, at)) + std::string(to) + std::string(name.substr(at + from.size())));
    }
  }
  if (name.size() > 1) {
    const char swapped = name[0] == 'l' ? 'r' : name[0] == 'r' ? 'l' : name[0] == 'L' ? 'R' : name[0] == 'R' ? 'L' : 0;
    if (swapped != 0) out.push_back(swapped + std::string(name.substr(1)));
  }
  return out;
}

}  // namespace

std::vector<JointIndex> mirror_map(const Skeleton& skeleton, std::string* out_error) {
  std::vector<JointIndex> twins(static_cast<std::size_t>(skeleton.joint_count()));
  for (int j = 0; j < skeleton.joint_count(); ++j) {
    const auto joint = static_cast<JointIndex>(j);
    JointIndex twin = joint;
    for (const std::string& candidate : twin_candidates(skeleton.name(joint))) {
      const JointIndex found = skeleton.find(candidate);
      if (found != kNoJoint) {
        twin = found;
        break;
      }
    }
    twins[static_cast<std::size_t>(j)] = twin;
  }
  for (int j = 0; j < skeleton.joint_count(); ++j) {
    const auto joint = static_cast<JointIndex>(j);
    const JointIndex twin = twins[static_cast<std::size_t>(j)];
    const JointIndex parent = skeleton.parent(joint);
    const JointIndex twin_parent = skeleton.parent(twin);
    const bool parents_agree = parent == kNoJoint
                                   ? twin_parent == kNoJoint
                                   : twin_parent != kNoJoint && twins[static_cast<std::size_t>(parent)] == twin_parent;
    if (!parents_agree) {
      if (out_error != nullptr) {
        *out_error = "joint '" + std::string(skeleton.name(joint)) + "' mirrors to '" +
                     std::string(skeleton.name(twin)) + "', whose parent is not the mirror of its parent";
      }
      return {};
    }
  }
  return twins;
}

Pose mirror(const Pose& pose, const std::vector<JointIndex>& twins) {
  Pose out;
  out.joint_count = pose.joint_count;
  for (int j = 0; j < pose.joint_count; ++j) {
    const auto k = static_cast<std::size_t>(j);
    const auto t = static_cast<std::size_t>(twins[k]);
    const Quat& q = pose.local_rotations[t];
    const Vec3& p = pose.local_translations[t];
    out.local_rotations[k] = Quat(q.w(), q.x(), -q.y(), -q.z());
    out.local_translations[k] = Vec3(-p.x(), p.y(), p.z());
  }
  return out;
}

JointIndex find_head_joint(const Skeleton& skeleton) {
  for (int j = 0; j < skeleton.joint_count(); ++j) {
    const std::string name = lower(skeleton.name(static_cast<JointIndex>(j)));
    if (name == "head" || name == "cc_base_head") return static_cast<JointIndex>(j);
  }
  return kNoJoint;
}

bool head_is_flipped(const Pose& pose, JointIndex head, float max_angle_rad) {
  if (head == kNoJoint) return false;
  return rotation_angle_between(pose.local_rotations[static_cast<std::size_t>(head)], Quat::Identity()) > max_angle_rad;
}

}  // namespace sparsecap::bake
