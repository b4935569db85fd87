// The one BVH writer: the header, the frame lines, a skeleton's take written whole or streamed.
#include "sparsecap/platform/bvh_writer.h"

#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstring>

#include <fcntl.h>
#include <unistd.h>

#include "sparsecap/core/limits.h"
#include "sparsecap/platform/text_file.h"

namespace sparsecap::platform {
namespace {

constexpr const char* kChannelNames[] = {"Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation"};

std::optional<TextError> invalid(std::string message) { return TextError{0, std::move(message)}; }

bool finite(const Vec3& v) { return std::isfinite(v.x()) && std::isfinite(v.y()) && std::isfinite(v.z()); }

bool frame_time_valid(double frame_time_s) { return frame_time_s > 0.0 && std::isfinite(frame_time_s); }

/// What a BVH reader takes as a joint name: one word of 1 to kMaxJointNameLength bytes, no
/// control characters, not a lone brace.
bool name_is_writable(std::string_view name) {
  if (name.empty() || name.size() > static_cast<std::size_t>(kMaxJointNameLength)) return false;
  if (name == "{" || name == "}") return false;
  for (const char c : name) {
    if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f || c == ' ') return false;
  }
  return true;
}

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

/// Right-aligns [text, text_end) in width characters at out; returns the end.
char* right_aligned(const char* text, const char* text_end, int width, char* out) {
  const auto size = static_cast<std::size_t>(text_end - text);
  if (width > static_cast<int>(size)) {
    const auto pad = static_cast<std::size_t>(width) - size;
    std::memset(out, ' ', pad);
    out += pad;
  }
  std::memcpy(out, text, size);
  return out + size;
}

/// Writes all of data at offset; 0, or the errno of the failure (ENOSPC when the kernel wrote
/// nothing and said nothing).
int write_all_at(int fd, const char* data, std::size_t size, std::uint64_t offset) {
  while (size > 0) {
    const ssize_t n = ::pwrite(fd, data, size, static_cast<off_t>(offset));
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) return errno != 0 ? errno : EIO;
    if (n == 0) return ENOSPC;
    data += n;
    size -= static_cast<std::size_t>(n);
    offset += static_cast<std::uint64_t>(n);
  }
  return 0;
}

}  // namespace

const char* bvh_channel_name(BvhChannel channel) { return kChannelNames[static_cast<int>(channel)]; }

std::optional<TextError> check_bvh_hierarchy(std::span<const BvhJoint> joints) {
  if (joints.empty()) return invalid("the clip has no joints");
  if (joints.size() > static_cast<std::size_t>(kMaxJoints)) {
    return invalid("the clip has " + std::to_string(joints.size()) + " joints; at most " + std::to_string(kMaxJoints) +
                   " are allowed");
  }
  // ancestors: the chain from the root to the previous joint, the only valid parents.
  std::vector<int> ancestors;
  for (std::size_t j = 0; j < joints.size(); ++j) {
    const BvhJoint& joint = joints[j];
    const std::string label = "joint " + std::to_string(j) + " " + quote_token(joint.name);
    if (!name_is_writable(joint.name)) {
      return invalid(label + ": a name must be 1 to " + std::to_string(kMaxJointNameLength) +
                     " bytes without spaces or control characters, and not a lone brace");
    }
    for (std::size_t k = 0; k < j; ++k) {
      if (joints[k].name == joint.name)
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

char* format_bvh_frames_field(std::uint64_t count, int width, char* out) {
  char digits[24];
  const char* const end = std::to_chars(digits, digits + sizeof digits, count).ptr;
  return right_aligned(digits, end, width, out);
}

char* format_bvh_frame_time_field(double frame_time_s, int width, char* out) {
  char digits[32];
  const char* const end = std::to_chars(digits, digits + sizeof digits, frame_time_s).ptr;
  return right_aligned(digits, end, width, out);
}

std::optional<TextError> write_bvh_header(std::span<const BvhJoint> joints, std::int64_t frame_count,
                                          double frame_time_s, BvhFieldWidths widths, std::string& out,
                                          BvhHeaderFields* out_fields) {
  if (std::optional<TextError> error = check_bvh_hierarchy(joints)) return error;
  if (frame_count < 0 || frame_count > kMaxBvhFrameCount) {
    return invalid("frame count must be 0 to " + std::to_string(kMaxBvhFrameCount) + ", found " +
                   std::to_string(frame_count));
  }
  if (!frame_time_valid(frame_time_s)) return invalid("frame time must be positive and finite");
  std::string text = "HIERARCHY\n";
  std::vector<int> open;  // joints whose brace is open; open.size() is the next joint's depth
  for (std::size_t j = 0; j < joints.size(); ++j) {
    const BvhJoint& joint = joints[j];
    while (!open.empty() && open.back() != joint.parent) {
      append_joint_close(joints[static_cast<std::size_t>(open.back())], static_cast<int>(open.size()) - 1, text);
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
    append_joint_close(joints[static_cast<std::size_t>(open.back())], static_cast<int>(open.size()) - 1, text);
    open.pop_back();
  }
  char field[64];
  BvhHeaderFields fields;
  text += "MOTION\nFrames: ";
  fields.frames_offset = out.size() + text.size();
  text.append(field, format_bvh_frames_field(static_cast<std::uint64_t>(frame_count), widths.frames, field));
  text += "\nFrame Time: ";
  fields.frame_time_offset = out.size() + text.size();
  text.append(field, format_bvh_frame_time_field(frame_time_s, widths.frame_time, field));
  text += '\n';
  out += text;
  if (out_fields != nullptr) *out_fields = fields;
  return std::nullopt;
}

char* format_bvh_frame(std::span<const float> values, char* out) {
  for (std::size_t i = 0; i < values.size(); ++i) {
    if (i > 0) *out++ = ' ';
    // 48 characters hold the longest fixed-notation float; the general form is the fallback
    // should fixed not fit (no finite float needs it).
    const std::to_chars_result r = std::to_chars(out, out + 48, values[i], std::chars_format::fixed);
    out = r.ec == std::errc{} ? r.ptr : std::to_chars(out, out + 48, values[i]).ptr;
  }
  *out++ = '\n';
  return out;
}

void write_bvh_frame(std::span<const float> values, std::string& out) {
  const std::size_t start = out.size();
  out.resize(start + bvh_frame_line_capacity(values.size()));
  char* const end = format_bvh_frame(values, out.data() + start);
  out.resize(static_cast<std::size_t>(end - out.data()));
}

std::vector<JointIndex> bvh_joint_order(const Skeleton& skeleton) {
  std::vector<JointIndex> order;
  std::vector<JointIndex> stack;
  if (skeleton.joint_count() > 0) stack.push_back(0);
  while (!stack.empty()) {
    const JointIndex j = stack.back();
    stack.pop_back();
    order.push_back(j);
    for (int c = skeleton.joint_count() - 1; c > j; --c) {
      if (skeleton.parent(static_cast<JointIndex>(c)) == j) stack.push_back(static_cast<JointIndex>(c));
    }
  }
  return order;
}

std::optional<TextError> BvhTakeLayout::build(const Skeleton& skeleton) {
  skeleton_ = &skeleton;
  joints_.clear();
  order_.clear();
  if (skeleton.joint_count() < 1) return invalid("the skeleton has no joints");
  order_ = bvh_joint_order(skeleton);
  std::vector<int> file_index(static_cast<std::size_t>(skeleton.joint_count()), -1);
  for (std::size_t i = 0; i < order_.size(); ++i) file_index[static_cast<std::size_t>(order_[i])] = static_cast<int>(i);
  using C = BvhChannel;
  for (const JointIndex j : order_) {
    BvhJoint joint;
    joint.name = std::string(skeleton.name(j));
    const JointIndex parent = skeleton.parent(j);
    joint.parent = parent == kNoJoint ? -1 : file_index[static_cast<std::size_t>(parent)];
    joint.offset = skeleton.rest_offset(j) * kBvhTakeUnitsPerMetre;
    joint.channels = j == 0 ? std::vector<C>{C::kXposition, C::kYposition, C::kZposition,
                                             C::kZrotation, C::kXrotation, C::kYrotation}
                            : std::vector<C>{C::kZrotation, C::kXrotation, C::kYrotation};
    // The End Site rule: exactly where the skeleton has one (a clip read and written back keeps
    // its structure).
    joint.has_end_site = skeleton.has_end_site(j);
    joint.end_site_offset =
        joint.has_end_site ? Vec3(skeleton.end_site_offset(j) * kBvhTakeUnitsPerMetre) : Vec3::Zero();
    joints_.push_back(std::move(joint));
  }
  return check_bvh_hierarchy(joints_);
}

int BvhTakeLayout::frame_values(const Pose& pose, std::span<float> out) const {
  std::size_t column = 0;
  int first_bad = -1;
  auto put = [&](float value) {
    if (first_bad < 0 && !std::isfinite(value)) first_bad = static_cast<int>(column);
    out[column++] = value;
  };
  // The position channels are translation - OFFSET in file units, subtracted before scaling so
  // that no multiply feeds an add: a compiler that contracts to fused multiply-adds (g++ for
  // aarch64) rounds it as one without them does.
  const Vec3 position = (pose.local_translations[0] - skeleton_->rest_offset(0)) * kBvhTakeUnitsPerMetre;
  for (int axis = 0; axis < 3; ++axis) put(position[axis]);
  for (const JointIndex j : order_) {
    // ZXY: R = Rz(a0) Rx(a1) Ry(a2), listed in the CHANNELS order.
    const Vec3 angles =
        euler_from_quat(EulerOrder::kZXY, pose.local_rotations[static_cast<std::size_t>(j)]) * radians_to_degrees(1.0f);
    for (int axis = 0; axis < 3; ++axis) put(angles[axis]);
  }
  return first_bad;
}

std::optional<TextError> write_bvh_take(const std::filesystem::path& path, const Skeleton& skeleton,
                                        double frame_time_s, std::span<const Pose> poses) {
  BvhTakeLayout layout;
  if (std::optional<TextError> error = layout.build(skeleton)) return error;
  if (static_cast<std::int64_t>(poses.size()) > kMaxBvhTakeFrames) {
    return invalid(std::to_string(poses.size()) + " frames; at most " + std::to_string(kMaxBvhTakeFrames) +
                   " are allowed");
  }
  std::string text;
  if (std::optional<TextError> error = write_bvh_header(layout.joints(), static_cast<std::int64_t>(poses.size()),
                                                        frame_time_s, kBvhTakeFieldWidths, text)) {
    return error;
  }
  std::vector<float> values(layout.value_count());
  for (std::size_t f = 0; f < poses.size(); ++f) {
    const Pose& pose = poses[f];
    if (pose.joint_count != skeleton.joint_count()) {
      return invalid("pose " + std::to_string(f) + " has " + std::to_string(pose.joint_count) +
                     " joints; the skeleton " + std::to_string(skeleton.joint_count()));
    }
    if (const int bad = layout.frame_values(pose, values); bad >= 0) {
      return invalid("frame " + std::to_string(f) + " channel " + std::to_string(bad) + " is not finite");
    }
    write_bvh_frame(values, text);
  }
  return write_text_file(path, text);
}

BvhTakeStream::~BvhTakeStream() {
  if (fd_ >= 0) ::close(fd_);
}

std::string BvhTakeStream::open(const std::string& path, const Skeleton& skeleton, double frame_time_s) {
  if (fd_ >= 0) {
    ::close(fd_);
    fd_ = -1;
  }
  if (std::optional<TextError> error = layout_.build(skeleton)) return error->message;
  std::string header;
  if (std::optional<TextError> error =
          write_bvh_header(layout_.joints(), 0, frame_time_s, kBvhTakeFieldWidths, header, &fields_)) {
    return error->message;
  }
  values_.assign(layout_.value_count(), 0.0f);
  line_.assign(bvh_frame_line_capacity(values_.size()), 0);
  fd_ = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd_ < 0) return path + ": " + std::strerror(errno);
  if (!write_all(fd_, header.data(), header.size()) || ::fdatasync(fd_) != 0) {
    const std::string why = path + ": " + std::strerror(errno);
    ::close(fd_);
    fd_ = -1;
    return why;
  }
  end_ = header.size();
  return "";
}

int BvhTakeStream::append(const Pose& pose) {
  if (fd_ < 0) return EBADF;
  if (layout_.frame_values(pose, values_) >= 0) {
    for (float& value : values_) {
      if (!std::isfinite(value)) value = 0.0f;
    }
  }
  const char* const end = format_bvh_frame(values_, line_.data());
  const auto size = static_cast<std::size_t>(end - line_.data());
  if (const int error = write_all_at(fd_, line_.data(), size, end_); error != 0) {
    // Never a torn line: cut the file back to the last whole one (shrinking needs no space).
    // Should that fail too, the next write at end_ covers the part, and close() cuts again.
    (void)::ftruncate(fd_, static_cast<off_t>(end_));
    return error;
  }
  end_ += size;
  return 0;
}

int BvhTakeStream::rewrite_fields(std::uint64_t frames, double frame_time_s) {
  if (fd_ < 0) return EBADF;
  char frames_field[32];
  char frame_time_field[40];
  const auto frames_size = static_cast<std::size_t>(
      format_bvh_frames_field(frames, kBvhTakeFieldWidths.frames, frames_field) - frames_field);
  const auto frame_time_size = static_cast<std::size_t>(
      format_bvh_frame_time_field(frame_time_s, kBvhTakeFieldWidths.frame_time, frame_time_field) - frame_time_field);
  // A field that outgrew its width would overwrite the next line: refuse it.
  if (frames_size != static_cast<std::size_t>(kBvhTakeFieldWidths.frames) ||
      frame_time_size != static_cast<std::size_t>(kBvhTakeFieldWidths.frame_time) || !frame_time_valid(frame_time_s)) {
    return EINVAL;
  }
  // The lines first, then the count that covers them (on disk at the next sync, or at close).
  if (::fdatasync(fd_) != 0) return errno != 0 ? errno : EIO;
  if (const int error = write_all_at(fd_, frame_time_field, frame_time_size, fields_.frame_time_offset)) return error;
  return write_all_at(fd_, frames_field, frames_size, fields_.frames_offset);
}

void BvhTakeStream::close(std::uint64_t frames, double frame_time_s) {
  if (fd_ < 0) return;
  (void)::ftruncate(fd_, static_cast<off_t>(end_));  // no partial line, whatever happened
  (void)rewrite_fields(frames, frame_time_s);
  (void)::fdatasync(fd_);  // the final count
  ::close(fd_);
  fd_ = -1;
}

}  // namespace sparsecap::platform
