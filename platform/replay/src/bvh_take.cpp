#include "sparsecap/replay/bvh_take.h"

#include <cmath>
#include <string>
#include <vector>

#include "sparsecap/platform/text_file.h"

namespace sparsecap::replay {
namespace {

using platform::TextError;

// Centimetres in the file; computed as tools/bvh computes it from its metres per unit (0.01),
// so the values are the same floats.
constexpr float kUnitsPerMetre = 1.0f / 0.01f;

bool one_word(std::string_view name) {
  if (name.empty() || name == "{" || name == "}") return false;
  for (const char c : name) {
    if (static_cast<unsigned char>(c) <= 0x20 || c == 0x7f) return false;
  }
  return true;
}

void append_offset(const Vec3& offset_m, const std::string& indent, std::string& out) {
  out += indent;
  out += "OFFSET";
  for (int axis = 0; axis < 3; ++axis) {
    out += ' ';
    platform::append_shortest_fixed(offset_m[axis] * kUnitsPerMetre, out);
  }
  out += '\n';
}

/// Appends joint j and its subtree at depth, and j to order.
void append_joint(const Skeleton& skeleton, JointIndex j, int depth, std::vector<JointIndex>& order, std::string& out) {
  const std::string indent(static_cast<std::size_t>(depth), '\t');
  order.push_back(j);
  out += indent + (j == 0 ? "ROOT " : "JOINT ") + std::string(skeleton.name(j)) + "\n" + indent + "{\n";
  append_offset(skeleton.rest_offset(j), indent + '\t', out);
  out += indent + (j == 0 ? "\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n"
                          : "\tCHANNELS 3 Zrotation Xrotation Yrotation\n");
  for (JointIndex c = j + 1; c < skeleton.joint_count(); ++c) {
    if (skeleton.parent(c) == j) append_joint(skeleton, c, depth + 1, order, out);
  }
  if (skeleton.has_end_site(j)) {
    out += indent + "\tEnd Site\n" + indent + "\t{\n";
    append_offset(skeleton.end_site_offset(j), indent + "\t\t", out);
    out += indent + "\t}\n";
  }
  out += indent + "}\n";
}

}  // namespace

std::optional<TextError> write_bvh_take(const std::filesystem::path& path, const Skeleton& skeleton, double frame_time_s,
                                        std::span<const Pose> poses) {
  if (skeleton.joint_count() < 1) return TextError{0, "the skeleton has no joints"};
  for (JointIndex j = 0; j < skeleton.joint_count(); ++j) {
    if (!one_word(skeleton.name(j))) {
      return TextError{0, "joint " + std::to_string(j) + ": a name must be one word without control characters"};
    }
  }
  if (!(frame_time_s > 0.0) || !std::isfinite(frame_time_s)) return TextError{0, "frame time must be positive and finite"};
  if (static_cast<std::int64_t>(poses.size()) > kMaxBvhTakeFrames) {
    return TextError{0, std::to_string(poses.size()) + " frames; at most " + std::to_string(kMaxBvhTakeFrames) + " are allowed"};
  }
  std::string text = "HIERARCHY\n";
  std::vector<JointIndex> order;
  append_joint(skeleton, 0, 0, order, text);
  text += "MOTION\nFrames: " + std::to_string(poses.size()) + "\nFrame Time: ";
  platform::append_shortest(frame_time_s, text);
  text += '\n';

  for (std::size_t f = 0; f < poses.size(); ++f) {
    const Pose& pose = poses[f];
    if (pose.joint_count != skeleton.joint_count()) {
      return TextError{0, "pose " + std::to_string(f) + " has " + std::to_string(pose.joint_count) + " joints; the skeleton " +
                              std::to_string(skeleton.joint_count())};
    }
    std::size_t column = 0;
    auto put = [&](float value) -> bool {
      if (!std::isfinite(value)) return false;
      if (column > 0) text += ' ';
      platform::append_shortest_fixed(value, text);
      ++column;
      return true;
    };
    for (const JointIndex j : order) {
      const auto s = static_cast<std::size_t>(j);
      bool finite = true;
      if (j == 0) {
        // As tools/bvh: the position channels are translation - OFFSET in file units, subtracted
        // before scaling so that no multiply feeds an add: a compiler that contracts to fused
        // multiply-adds (g++ for aarch64) rounds it as one without them does.
        const Vec3 position = (pose.local_translations[s] - skeleton.rest_offset(j)) * kUnitsPerMetre;
        for (int axis = 0; axis < 3 && finite; ++axis) finite = put(position[axis]);
      }
      // ZXY: R = Rz(a0) Rx(a1) Ry(a2), listed in the CHANNELS order.
      const Vec3 angles = euler_from_quat(EulerOrder::kZXY, pose.local_rotations[s]) * radians_to_degrees(1.0f);
      for (int axis = 0; axis < 3 && finite; ++axis) finite = put(angles[axis]);
      if (!finite) {
        return TextError{0, "frame " + std::to_string(f) + " channel " + std::to_string(column) + " is not finite"};
      }
    }
    text += '\n';
  }
  return platform::write_text_file(path, text);
}

}  // namespace sparsecap::replay
