#include "sparsecap/tools/bvh_pose.h"

#include <array>
#include <cmath>
#include <string>

#include "sparsecap/core/limits.h"
#include "text_scan.h"

namespace sparsecap::tools {
namespace {

bool positive_finite(double value) { return value > 0.0 && std::isfinite(value); }

/// True when the channels are at most six and none repeats.
bool channels_valid(std::span<const BvhChannel> channels) {
  if (channels.size() > static_cast<std::size_t>(kMaxBvhChannelsPerJoint)) return false;
  std::array<bool, 6> seen{};
  for (const BvhChannel channel : channels) {
    const auto c = static_cast<std::size_t>(channel);
    if (c >= seen.size() || seen[c]) return false;
    seen[c] = true;
  }
  return true;
}

/// Where each axis' angle goes in the angle vector of an Euler order.
std::array<int, 3> slot_of_axis(EulerOrder order) {
  std::array<int, 3> slots{};
  for (int i = 0; i < 3; ++i) slots[static_cast<std::size_t>(euler_axis(order, i))] = i;
  return slots;
}

}  // namespace

float guess_metres_per_unit(std::string_view path) {
  std::size_t start = 0;
  while (start <= path.size()) {
    std::size_t end = path.find_first_of("/\\", start);
    if (end == std::string_view::npos) end = path.size();
    if (path.substr(start, end - start) == "cmu-hahne") return kMetresPerCmuUnit;
    start = end + 1;
  }
  return kMetresPerCentimetre;
}

std::optional<float> parse_metres_per_unit(std::string_view text) {
  struct Named {
    const char* name;
    float metres;
  };
  for (const Named unit : {Named{"m", 1.0f}, Named{"cm", kMetresPerCentimetre}, Named{"mm", 0.001f},
                           Named{"in", 0.0254f}, Named{"cmu", kMetresPerCmuUnit}}) {
    if (detail::iequals(text, unit.name)) return unit.metres;
  }
  float value = 0.0f;
  if (detail::parse_float(text, value) == detail::NumberStatus::ok && value > 0.0f) return value;
  return std::nullopt;
}

EulerOrder bvh_rotation_order(std::span<const BvhChannel> channels) {
  std::array<int, 3> axes{};
  std::array<bool, 3> listed{};
  std::size_t count = 0;
  for (const BvhChannel channel : channels) {
    const int axis = channel_axis(channel);
    if (is_rotation(channel) && !listed[static_cast<std::size_t>(axis)]) {
      listed[static_cast<std::size_t>(axis)] = true;
      axes[count++] = axis;
    }
  }
  for (int axis = 0; axis < 3; ++axis) {
    if (!listed[static_cast<std::size_t>(axis)]) axes[count++] = axis;
  }
  for (const EulerOrder order : kAllEulerOrders) {
    if (euler_axis(order, 0) == axes[0] && euler_axis(order, 1) == axes[1]) return order;
  }
  return EulerOrder::kXYZ;  // not reached: the three axes are distinct
}

Result bvh_to_skeleton(const BvhClip& clip, float metres_per_unit, Skeleton& out_skeleton) {
  if (!positive_finite(metres_per_unit) || clip.joints.empty()) return Result::invalid_argument;
  if (clip.joints.size() > static_cast<std::size_t>(kMaxJoints)) return Result::capacity_exceeded;
  Skeleton skeleton;
  for (std::size_t j = 0; j < clip.joints.size(); ++j) {
    const BvhJoint& joint = clip.joints[j];
    if (joint.parent < -1 || joint.parent >= static_cast<int>(j)) return Result::invalid_argument;
    JointIndex index = kNoJoint;
    const Result added =
        skeleton.add_joint(joint.name, static_cast<JointIndex>(joint.parent), joint.offset * metres_per_unit, &index);
    if (failed(added)) return added == Result::bad_hierarchy ? Result::invalid_argument : added;
    if (joint.has_end_site) {
      if (const Result r = skeleton.set_end_site(index, joint.end_site_offset * metres_per_unit); failed(r)) return r;
    }
  }
  out_skeleton = skeleton;
  return Result::ok;
}

Result bvh_values_to_pose(const BvhClip& clip, std::span<const float> values, float metres_per_unit, Pose& out_pose) {
  if (!positive_finite(metres_per_unit)) return Result::invalid_argument;
  if (clip.joints.size() > static_cast<std::size_t>(kMaxJoints)) return Result::capacity_exceeded;
  if (values.size() != static_cast<std::size_t>(clip.channel_count())) return Result::invalid_argument;
  for (const BvhJoint& joint : clip.joints) {
    if (!channels_valid(joint.channels)) return Result::invalid_argument;
  }
  std::size_t column = 0;
  for (std::size_t j = 0; j < clip.joints.size(); ++j) {
    const BvhJoint& joint = clip.joints[j];
    const EulerOrder order = bvh_rotation_order(joint.channels);
    const std::array<int, 3> slots = slot_of_axis(order);
    Vec3 angles_deg = Vec3::Zero();
    Vec3 position = Vec3::Zero();
    for (const BvhChannel channel : joint.channels) {
      const float value = values[column++];
      const auto axis = static_cast<std::size_t>(channel_axis(channel));
      if (is_rotation(channel)) {
        angles_deg[slots[axis]] = value;
      } else {
        position[static_cast<int>(axis)] = value;
      }
    }
    out_pose.local_rotations[j] = quat_from_euler(order, angles_deg * degrees_to_radians(1.0f));
    out_pose.local_translations[j] = (joint.offset + position) * metres_per_unit;
  }
  out_pose.joint_count = static_cast<int>(clip.joints.size());
  return Result::ok;
}

Result bvh_frame_to_pose(const BvhClip& clip, int frame, float metres_per_unit, Pose& out_pose) {
  if (frame < 0 || frame >= clip.frame_count) return Result::invalid_argument;
  const auto columns = static_cast<std::uint64_t>(clip.channel_count());
  if (clip.motion.size() != static_cast<std::uint64_t>(clip.frame_count) * columns) return Result::invalid_argument;
  return bvh_values_to_pose(clip, clip.frame(frame), metres_per_unit, out_pose);
}

std::vector<BvhChannelList> default_bvh_channel_layout(const Skeleton& skeleton) {
  using C = BvhChannel;
  std::vector<BvhChannelList> layout(static_cast<std::size_t>(skeleton.joint_count()),
                                     BvhChannelList{C::kZrotation, C::kXrotation, C::kYrotation});
  if (!layout.empty()) {
    layout[0] = {C::kXposition, C::kYposition, C::kZposition, C::kZrotation, C::kXrotation, C::kYrotation};
  }
  return layout;
}

Result bvh_from_poses(const Skeleton& skeleton, std::span<const BvhChannelList> channels_per_joint,
                      float metres_per_unit, double frame_time_s, std::span<const Pose> poses, BvhClip& out_clip) {
  const auto joint_count = static_cast<std::size_t>(skeleton.joint_count());
  if (joint_count == 0 || channels_per_joint.size() != joint_count) return Result::invalid_argument;
  if (!positive_finite(metres_per_unit) || !positive_finite(frame_time_s)) return Result::invalid_argument;
  if (poses.size() > static_cast<std::size_t>(kMaxBvhFrameCount)) return Result::invalid_argument;
  for (const BvhChannelList& channels : channels_per_joint) {
    if (!channels_valid(channels)) return Result::invalid_argument;
  }
  for (const Pose& pose : poses) {
    if (pose.joint_count != skeleton.joint_count()) return Result::invalid_argument;
  }

  const std::vector<JointIndex> order = platform::bvh_joint_order(skeleton);
  std::vector<int> clip_index(joint_count, -1);
  for (std::size_t i = 0; i < order.size(); ++i) clip_index[static_cast<std::size_t>(order[i])] = static_cast<int>(i);

  BvhClip clip;
  clip.frame_time_s = frame_time_s;
  clip.frame_count = static_cast<int>(poses.size());
  clip.joints.resize(joint_count);
  const float units_per_metre = 1.0f / metres_per_unit;
  for (std::size_t i = 0; i < order.size(); ++i) {
    const JointIndex s = order[i];
    BvhJoint& joint = clip.joints[i];
    joint.name = std::string(skeleton.name(s));
    const JointIndex parent = skeleton.parent(s);
    joint.parent = parent == kNoJoint ? -1 : clip_index[static_cast<std::size_t>(parent)];
    joint.offset = skeleton.rest_offset(s) * units_per_metre;
    joint.channels = channels_per_joint[static_cast<std::size_t>(s)];
    joint.has_end_site = skeleton.has_end_site(s);  // the End Site rule (platform/bvh_writer.h)
    joint.end_site_offset = joint.has_end_site ? Vec3(skeleton.end_site_offset(s) * units_per_metre) : Vec3::Zero();
  }

  clip.motion.reserve(poses.size() * static_cast<std::size_t>(clip.channel_count()));
  for (const Pose& pose : poses) {
    for (std::size_t i = 0; i < order.size(); ++i) {
      const auto s = static_cast<std::size_t>(order[i]);
      const BvhJoint& joint = clip.joints[i];
      const EulerOrder euler = bvh_rotation_order(joint.channels);
      const std::array<int, 3> slots = slot_of_axis(euler);
      const Vec3 angles_deg = euler_from_quat(euler, pose.local_rotations[s]) * radians_to_degrees(1.0f);
      // Subtracted before scaling: no multiply feeds an add, so builds that contract to fused
      // multiply-adds (g++ for aarch64) write the bytes of builds that do not.
      const Vec3 position = (pose.local_translations[s] - skeleton.rest_offset(order[i])) * units_per_metre;
      for (const BvhChannel channel : joint.channels) {
        const auto axis = static_cast<std::size_t>(channel_axis(channel));
        clip.motion.push_back(is_rotation(channel) ? angles_deg[slots[axis]] : position[static_cast<int>(axis)]);
      }
    }
  }
  out_clip = std::move(clip);
  return Result::ok;
}

}  // namespace sparsecap::tools
