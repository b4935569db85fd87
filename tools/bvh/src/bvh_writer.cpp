// BVH writer: checks, then the header and the frame lines, separately so a recorder can
// stream frames after the header.
#include <cmath>
#include <string>
#include <vector>

#include "sparsecap/core/limits.h"
#include "sparsecap/platform/text_file.h"
#include "sparsecap/tools/bvh.h"
#include "text_scan.h"

namespace sparsecap::tools {
namespace {

std::optional<TextError> invalid(std::string message) { return TextError{0, std::move(message)}; }

bool finite(const Vec3& v) { return std::isfinite(v.x()) && std::isfinite(v.y()) && std::isfinite(v.z()); }

using platform::append_shortest;
using platform::append_shortest_fixed;

void append_indent(int depth, std::string& out) { out.append(static_cast<std::size_t>(depth), '\t'); }

void append_offset(const Vec3& offset, int depth, std::string& out) {
  append_indent(depth, out);
  out += "OFFSET";
  for (int axis = 0; axis < 3; ++axis) {
    out += ' ';
    append_shortest_fixed(offset[axis], out);
  }
  out += '\n';
}

/// Writes the End Site (if any) and the closing brace of a joint at depth.
void append_joint_close(const BvhJoint& joint, int depth, std::string& out) {
  if (joint.has_end_site) {
    append_indent(depth + 1, out);
    out += "End Site\n";
    append_indent(depth + 1, out);
    out += "{\n";
    append_offset(joint.end_site_offset, depth + 2, out);
    append_indent(depth + 1, out);
    out += "}\n";
  }
  append_indent(depth, out);
  out += "}\n";
}

/// What the reader accepts as a joint name: one word of 1 to kMaxJointNameLength bytes, no
/// control characters, not a lone brace.
bool name_is_writable(std::string_view name) {
  if (name.empty() || name.size() > static_cast<std::size_t>(kMaxJointNameLength)) return false;
  if (name == "{" || name == "}") return false;
  for (const char c : name) {
    if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f || c == ' ') return false;
  }
  return true;
}

}  // namespace

std::optional<TextError> check_bvh_hierarchy(const BvhClip& clip) {
  if (clip.joints.empty()) return invalid("the clip has no joints");
  if (clip.joints.size() > static_cast<std::size_t>(kMaxJoints)) {
    return invalid("the clip has " + std::to_string(clip.joints.size()) + " joints; at most " +
                   std::to_string(kMaxJoints) + " are allowed");
  }
  // ancestors: the chain from the root to the previous joint, the only valid parents.
  std::vector<int> ancestors;
  for (std::size_t j = 0; j < clip.joints.size(); ++j) {
    const BvhJoint& joint = clip.joints[j];
    const std::string label = "joint " + std::to_string(j) + " " + detail::quote(joint.name);
    if (!name_is_writable(joint.name)) {
      return invalid(label + ": a name must be 1 to " + std::to_string(kMaxJointNameLength) +
                     " bytes without spaces or control characters, and not a lone brace");
    }
    for (std::size_t k = 0; k < j; ++k) {
      if (clip.joints[k].name == joint.name)
        return invalid(label + ": duplicate name (also joint " + std::to_string(k) + ")");
    }
    if (j == 0) {
      if (joint.parent != -1) return invalid(label + ": the first joint is the root; its parent must be -1");
    } else {
      while (!ancestors.empty() && ancestors.back() != joint.parent) ancestors.pop_back();
      if (ancestors.empty()) {
        return invalid(label + ": parent " + std::to_string(joint.parent) +
                       " is not the previous joint or one of its ancestors (joints must be in depth-first order)");
      }
    }
    ancestors.push_back(static_cast<int>(j));
    if (joint.channels.size() > static_cast<std::size_t>(kMaxBvhChannelsPerJoint)) {
      return invalid(label + ": more than 6 channels");
    }
    for (std::size_t a = 0; a < joint.channels.size(); ++a) {
      for (std::size_t b = 0; b < a; ++b) {
        if (joint.channels[a] == joint.channels[b]) {
          return invalid(label + ": channel " + std::string(bvh_channel_name(joint.channels[a])) + " listed twice");
        }
      }
    }
    if (!finite(joint.offset) || (joint.has_end_site && !finite(joint.end_site_offset))) {
      return invalid(label + ": offsets must be finite");
    }
  }
  return std::nullopt;
}

std::optional<TextError> check_bvh_clip(const BvhClip& clip) {
  if (std::optional<TextError> error = check_bvh_hierarchy(clip)) return error;
  if (clip.frame_count < 0 || clip.frame_count > kMaxBvhFrameCount) {
    return invalid("frame count must be 0 to " + std::to_string(kMaxBvhFrameCount) + ", found " +
                   std::to_string(clip.frame_count));
  }
  if (!(clip.frame_time_s > 0.0) || !std::isfinite(clip.frame_time_s))
    return invalid("frame time must be positive and finite");
  const auto expected = static_cast<std::uint64_t>(clip.frame_count) * static_cast<std::uint64_t>(clip.channel_count());
  if (clip.motion.size() != expected) {
    return invalid("motion holds " + std::to_string(clip.motion.size()) + " values; frames x channels is " +
                   std::to_string(expected));
  }
  for (std::size_t i = 0; i < clip.motion.size(); ++i) {
    if (!std::isfinite(clip.motion[i])) {
      const std::size_t columns = static_cast<std::size_t>(clip.channel_count());
      return invalid("frame " + std::to_string(i / columns) + " channel " + std::to_string(i % columns) +
                     " is not finite");
    }
  }
  return std::nullopt;
}

std::optional<TextError> write_bvh_header(const BvhClip& clip, std::string& out, int frames_field_width,
                                          std::size_t* out_frames_field_offset) {
  if (std::optional<TextError> error = check_bvh_hierarchy(clip)) return error;
  if (!(clip.frame_time_s > 0.0) || !std::isfinite(clip.frame_time_s))
    return invalid("frame time must be positive and finite");
  std::string text = "HIERARCHY\n";
  std::vector<int> open;  // joints whose brace is open; open.size() is the next joint's depth
  for (std::size_t j = 0; j < clip.joints.size(); ++j) {
    const BvhJoint& joint = clip.joints[j];
    while (!open.empty() && open.back() != joint.parent) {
      append_joint_close(clip.joints[static_cast<std::size_t>(open.back())], static_cast<int>(open.size()) - 1, text);
      open.pop_back();
    }
    const int depth = static_cast<int>(open.size());
    append_indent(depth, text);
    text += j == 0 ? "ROOT " : "JOINT ";
    text += joint.name;
    text += '\n';
    append_indent(depth, text);
    text += "{\n";
    append_offset(joint.offset, depth + 1, text);
    if (!joint.channels.empty()) {
      append_indent(depth + 1, text);
      text += "CHANNELS " + std::to_string(joint.channels.size());
      for (const BvhChannel channel : joint.channels) {
        text += ' ';
        text += bvh_channel_name(channel);
      }
      text += '\n';
    }
    open.push_back(static_cast<int>(j));
  }
  while (!open.empty()) {
    append_joint_close(clip.joints[static_cast<std::size_t>(open.back())], static_cast<int>(open.size()) - 1, text);
    open.pop_back();
  }
  text += "MOTION\nFrames: ";
  const std::size_t field_offset = out.size() + text.size();
  const std::string count = std::to_string(clip.frame_count);
  if (frames_field_width > static_cast<int>(count.size())) {
    text.append(static_cast<std::size_t>(frames_field_width) - count.size(), ' ');
  }
  text += count;
  text += "\nFrame Time: ";
  append_shortest(clip.frame_time_s, text);
  text += '\n';
  out += text;
  if (out_frames_field_offset != nullptr) *out_frames_field_offset = field_offset;
  return std::nullopt;
}

void write_bvh_frame(std::span<const float> values, std::string& out) {
  for (std::size_t i = 0; i < values.size(); ++i) {
    if (i > 0) out += ' ';
    append_shortest_fixed(values[i], out);
  }
  out += '\n';
}

std::optional<TextError> write_bvh(const BvhClip& clip, std::string& out) {
  if (std::optional<TextError> error = check_bvh_clip(clip)) return error;
  if (std::optional<TextError> error = write_bvh_header(clip, out)) return error;
  for (int f = 0; f < clip.frame_count; ++f) write_bvh_frame(clip.frame(f), out);
  return std::nullopt;
}

std::optional<TextError> write_bvh_file(const std::filesystem::path& path, const BvhClip& clip) {
  std::string text;
  if (std::optional<TextError> error = write_bvh(clip, text)) return error;
  return platform::write_text_file(path, text);
}

}  // namespace sparsecap::tools
