// The one BVH writer (docs/conventions.md, "BVH output"): every BVH byte this project writes -
// tools/bvh's clip export, `sparsecap replay`'s take, the live daemon's crash-safe take - comes
// from here. Board-side (platform level) so the board program can use it.
//
// One format:
//   - numbers: every OFFSET and frame value is the shortest fixed-notation decimal that reads
//     back as exactly the float (std::to_chars: exact, locale-free); the Frame Time is the
//     shortest decimal that reads back as exactly the double;
//   - End Sites: a joint gets an End Site block exactly where the skeleton (or clip) has one,
//     on a leaf or not, and nowhere else (no invented zero End Site on a bare leaf): a clip read
//     and written back keeps its structure, and every skeleton read from BVH has its leaves'
//     End Sites already;
//   - LF line endings, tab indentation, "Frames: " and "Frame Time: " right-aligned in a field
//     width given by the caller (0: no padding). Takes (both modes below) use kBvhTakeFieldWidths
//     so that the streaming writer can rewrite the two fields in place, and so that a take
//     written whole and the same frames streamed are the same bytes.
// Two modes for a skeleton's take (root "Xposition Yposition Zposition Zrotation Xrotation
// Yrotation", every other joint "Zrotation Xrotation Yrotation", centimetres and degrees, joints
// in depth-first order, children in index order):
//   - whole file: write_bvh_take();
//   - streaming: BvhTakeStream (the crash-safe rules of live::BvhRecorder, docs/run.md
//     "Recording guarantee": header synced at open, one pwrite per whole line, a failed write
//     cut back to the last whole line, the fields rewritten only after an fdatasync).
// Allocates only at set-up (strings, the line buffer); BvhTakeStream::append never allocates.
// Never throws.
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "sparsecap/core/math.h"
#include "sparsecap/core/pose.h"
#include "sparsecap/core/skeleton.h"
#include "sparsecap/platform/text_error.h"

namespace sparsecap::platform {

/// One BVH channel: a translation or a rotation about one axis.
enum class BvhChannel : std::uint8_t { kXposition, kYposition, kZposition, kXrotation, kYrotation, kZrotation };

/// Most channels one joint may have (three positions and three rotations).
inline constexpr int kMaxBvhChannelsPerJoint = 6;
/// Largest Frames: count written (and accepted by tools/bvh's reader).
inline constexpr std::int64_t kMaxBvhFrameCount = 10'000'000;

/// True for the three rotation channels.
constexpr bool is_rotation(BvhChannel channel) { return channel >= BvhChannel::kXrotation; }
/// Axis of a channel: 0 = X, 1 = Y, 2 = Z.
constexpr int channel_axis(BvhChannel channel) { return static_cast<int>(channel) % 3; }
/// The channel's BVH name, such as "Zrotation"; never null.
const char* bvh_channel_name(BvhChannel channel);

/// One ROOT or JOINT in file terms.
struct BvhJoint {
  /// One word, unique in the hierarchy, at most kMaxJointNameLength bytes.
  std::string name;
  /// Index of the parent in the joint list; -1 for the root.
  int parent = -1;
  /// OFFSET: the joint origin in the parent's frame, file units.
  Vec3 offset = Vec3::Zero();
  /// CHANNELS in file order (0 to 6, no channel twice); their values are consecutive columns
  /// of a frame line, joints in list order.
  std::vector<BvhChannel> channels;
  /// True when the joint has an End Site block (a leaf point, not a joint).
  bool has_end_site = false;
  /// End Site OFFSET in this joint's frame, file units; meaningful when has_end_site.
  Vec3 end_site_offset = Vec3::Zero();
};

/// Checks that the hierarchy can be written and read back: 1 to kMaxJoints joints in
/// depth-first order (each joint's parent the joint before it or one of its ancestors), names
/// unique, 1 to kMaxJointNameLength bytes, free of spaces and control characters and not a lone
/// brace, at most 6 distinct channels per joint, finite offsets. nullopt when fine; else a
/// line-0 TextError naming the joint.
std::optional<TextError> check_bvh_hierarchy(std::span<const BvhJoint> joints);

/// Widths of the two header fields a streaming writer rewrites in place (0: no padding).
struct BvhFieldWidths {
  int frames = 0;
  int frame_time = 0;
};
/// The widths every take uses: 10 digits of frames (over a year at 240 Hz) and 24 characters
/// of frame time (the longest shortest-decimal double is 24 characters).
inline constexpr BvhFieldWidths kBvhTakeFieldWidths{10, 24};

/// Where the two fields stand in the header text (just after "Frames: " and "Frame Time: ").
struct BvhHeaderFields {
  std::size_t frames_offset = 0;
  std::size_t frame_time_offset = 0;
};

/// Appends HIERARCHY ... MOTION, Frames: and Frame Time: lines. out_fields, when given,
/// receives the offsets of the two fields in out. Fails, leaving out unchanged, when
/// check_bvh_hierarchy fails, frame_count is outside [0, kMaxBvhFrameCount] or the frame time
/// is not positive and finite.
std::optional<TextError> write_bvh_header(std::span<const BvhJoint> joints, std::int64_t frame_count,
                                          double frame_time_s, BvhFieldWidths widths, std::string& out,
                                          BvhHeaderFields* out_fields = nullptr);

/// Writes the Frames: field: count right-aligned in width characters (the digits alone when
/// they are longer). Returns the end of what it wrote; out must hold max(width, 20) bytes.
/// Never allocates.
char* format_bvh_frames_field(std::uint64_t count, int width, char* out);
/// Writes the Frame Time: field likewise (the shortest decimal of frame_time_s); out must hold
/// max(width, 32) bytes. Never allocates.
char* format_bvh_frame_time_field(double frame_time_s, int width, char* out);

/// Bytes one frame line of value_count values may take (values, separators, LF).
constexpr std::size_t bvh_frame_line_capacity(std::size_t value_count) { return value_count * 49 + 1; }
/// Writes one frame line: the values separated by spaces, each the shortest fixed-notation
/// decimal that reads back as the same float, then LF. out must hold
/// bvh_frame_line_capacity(values.size()) bytes; returns the end of the line. Values should be
/// finite (a non-finite one is written as to_chars spells it, and readers reject it). Never
/// allocates.
char* format_bvh_frame(std::span<const float> values, char* out);
/// format_bvh_frame appended to out.
void write_bvh_frame(std::span<const float> values, std::string& out);

/// Centimetres per metre in takes (computed as tools/bvh computes it from its 0.01 metres per
/// unit, so the floats are the same).
inline constexpr float kBvhTakeUnitsPerMetre = 1.0f / 0.01f;

/// The skeleton's joints in depth-first order, children in index order (the skeleton's own
/// order whenever it came from a BVH file).
std::vector<JointIndex> bvh_joint_order(const Skeleton& skeleton);
/// A skeleton's take in file terms: its joints (default channels, centimetres, End Sites) and
/// how a pose becomes one frame line's values.
class BvhTakeLayout {
 public:
  /// Builds the layout; fails with a line-0 TextError when the skeleton has no joints or a
  /// joint the hierarchy check refuses (check_bvh_hierarchy).
  std::optional<TextError> build(const Skeleton& skeleton);

  std::span<const BvhJoint> joints() const { return joints_; }
  /// Values per frame line: 6 for the root, 3 for every other joint.
  std::size_t value_count() const { return order_.size() * 3 + 3; }
  /// Writes the frame values of pose (a pose of the skeleton given to build(), which must still
  /// be alive) into out (value_count() floats): root position (translation - rest offset) in
  /// centimetres, then ZXY Euler angles in degrees per joint in file order. Returns the index of
  /// the first value that is not finite, or -1. Never allocates.
  int frame_values(const Pose& pose, std::span<float> out) const;

 private:
  const Skeleton* skeleton_ = nullptr;
  std::vector<BvhJoint> joints_;
  std::vector<JointIndex> order_;
};

/// The most frames a take holds.
inline constexpr std::int64_t kMaxBvhTakeFrames = kMaxBvhFrameCount;

/// Writes (replaces) the take at path in one go: poses of skeleton, frame_time_s apart. Fails
/// with a line-0 TextError, writing nothing, when the layout cannot be built, a pose's joint
/// count differs from the skeleton's, frame_time_s is not positive and finite, there are more
/// than kMaxBvhTakeFrames poses, or a value is not finite ("frame F channel C is not finite");
/// or when the file cannot be created or written (it may then hold part of the take).
std::optional<TextError> write_bvh_take(const std::filesystem::path& path, const Skeleton& skeleton,
                                        double frame_time_s, std::span<const Pose> poses);

/// A take written frame by frame, durable line by line (see the top of this file). The bytes
/// after close(frames, frame_time_s) equal write_bvh_take's for the same poses and frame time.
/// Not thread-safe except that rewrite_fields() may run on another thread than append() (the
/// two write disjoint bytes); the caller serialises rewrite_fields() with itself and close().
class BvhTakeStream {
 public:
  BvhTakeStream() = default;
  ~BvhTakeStream();
  BvhTakeStream(const BvhTakeStream&) = delete;
  BvhTakeStream& operator=(const BvhTakeStream&) = delete;

  /// Creates (replaces) the file, writes the header with a count of 0 and frame_time_s, and
  /// fdatasyncs it. skeleton must outlive the stream. Returns "" or why it failed (the layout,
  /// "PATH: reason" for the file).
  std::string open(const std::string& path, const Skeleton& skeleton, double frame_time_s);
  /// Appends pose's line with one pwrite at the end of the last whole line; a value that is not
  /// finite is written as 0 (the take must stay readable). 0, or the errno of a failed write
  /// (ENOSPC when the kernel wrote nothing and said nothing), after which the file is cut back
  /// to the last whole line and the next append writes at the same place. EBADF when not open.
  /// Never allocates.
  int append(const Pose& pose);
  /// fdatasyncs the lines so far, then rewrites the two fields with frames and frame_time_s:
  /// the count on disk never exceeds the lines on disk. 0, or the errno of the failure.
  int rewrite_fields(std::uint64_t frames, double frame_time_s);
  /// Cuts any partial line, rewrites the fields, fdatasyncs and closes; harmless when not open.
  void close(std::uint64_t frames, double frame_time_s);

  bool is_open() const { return fd_ >= 0; }

 private:
  BvhTakeLayout layout_;
  std::vector<float> values_;
  std::vector<char> line_;
  int fd_ = -1;
  BvhHeaderFields fields_;
  std::uint64_t end_ = 0;  ///< file size up to the last whole line (where the next line goes)
};

}  // namespace sparsecap::platform
