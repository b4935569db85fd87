// BVH (Biovision Hierarchy) clips in file terms, and their reader and writer.
//
// A BvhClip holds what the file says: joint names, OFFSETs in file units, CHANNELS in file
// order, End Sites, and the motion as floats in file units and degrees. Nothing is converted
// here; bvh_pose.h turns a clip into a core Skeleton and Poses (metres, radians) and back.
// Reading accepts LF, CRLF and both mixed, tabs and any spacing, any channel order and 0 to 6
// channels on any joint. Every failure is returned as a TextError with a line number; nothing
// is thrown.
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
#include "sparsecap/platform/bvh_writer.h"
#include "sparsecap/tools/text_error.h"

namespace sparsecap::tools {

/// The file-level types and the writer are the board's (platform/bvh_writer.h, the one BVH
/// writer); tools/bvh adds the clip, the reader and the conversions.
using platform::bvh_channel_name;
using platform::BvhChannel;
using platform::BvhJoint;
using platform::channel_axis;
using platform::is_rotation;
using platform::kMaxBvhChannelsPerJoint;
using platform::kMaxBvhFrameCount;
using platform::write_bvh_frame;

/// The channel named name (ASCII case-insensitive, "zROTATION" works); nullopt for anything else.
std::optional<BvhChannel> parse_bvh_channel(std::string_view name);

/// A whole clip in file terms.
struct BvhClip {
  /// Depth-first file order: the root first, every joint after its parent, and each joint's
  /// parent either the joint before it or an ancestor of that joint.
  std::vector<BvhJoint> joints;
  /// Frames held in motion (after any frames the reader skipped).
  int frame_count = 0;
  /// Seconds between frames: the header's Frame Time unless the reader was given a rate.
  double frame_time_s = 0.0;
  /// frame_count * channel_count() values, row-major (frame by frame), file units and degrees.
  std::vector<float> motion;
  /// File frame number of frame 0 (non-zero when the reader skipped leading frames).
  int first_file_frame = 0;

  /// Total number of channels of all joints, i.e. motion columns.
  int channel_count() const;
  /// The channel values of frame f (read-only or writable); f must lie in [0, frame_count) and
  /// motion must be sized frame_count * channel_count().
  std::span<const float> frame(int f) const;
  std::span<float> frame(int f);
  /// Index of the joint with this exact name, or -1.
  int find_joint(std::string_view name) const;
  /// Column of joint j's first channel in a frame row; j must lie in [0, joints.size()].
  int first_column(int j) const;
};

/// How to read a clip.
struct BvhReadOptions {
  /// When > 0, frame_time_s becomes 1 / fps_override instead of the header's Frame Time (the
  /// cmu-daz salsa and subject 88 headers are wrong; clips.tsv true_fps is right).
  double fps_override = 0.0;
  /// Drop file frame 0 (a T-pose the converter added).
  bool drop_first_frame = false;
  /// Drop file frames [0, skip_leading_frames); with drop_first_frame, max(1, this) are dropped.
  int skip_leading_frames = 0;
  /// Trust the frame lines over the Frames: count (a recording cut by power loss): return every
  /// complete frame line whether there are fewer or more than the count, drop an incomplete
  /// last line, and say so in BvhReadResult::warnings. When false, any mismatch is an error.
  bool trust_frame_lines = false;
};

/// What read_bvh returns: the clip, or the first error found.
struct [[nodiscard]] BvhReadResult {
  /// The clip; meaningful only when ok().
  BvhClip clip;
  /// The first error, with its line; nullopt on success.
  std::optional<TextError> error;
  /// Non-fatal notes (frame lines trusted over the count, an incomplete last line dropped).
  std::vector<std::string> warnings;
  /// The header's Frames: count and Frame Time, before any option was applied.
  std::int64_t header_frame_count = 0;
  double header_frame_time_s = 0.0;

  /// True when the file was read.
  bool ok() const { return !error.has_value(); }
};

/// Parses a whole BVH file held in memory; fails (error set) on the first malformed construct
/// with its line number: missing brace, wrong channel count, unknown channel, non-numeric or
/// non-finite value, truncated or overlong motion, frame count outside [0, kMaxBvhFrameCount]
/// or (a hierarchy without channels) more than the lines left in the text,
/// non-positive frame time, duplicate joint name, more than kMaxJoints joints, a name longer
/// than kMaxJointNameLength or holding a control character, unexpected end of file, or
/// out-of-range options.
BvhReadResult read_bvh(std::string_view text, const BvhReadOptions& options = {});

/// Reads the file into memory and parses it with read_bvh; fails also (error line 0) when the
/// file cannot be read, is not a regular file (a FIFO, a device, a folder: refused unread) or
/// is larger than platform::kMaxTextFileBytes (platform::read_text_file).
BvhReadResult read_bvh_file(const std::filesystem::path& path, const BvhReadOptions& options = {});

/// platform::check_bvh_hierarchy of the clip's joints: 1 to kMaxJoints joints in depth-first
/// order, names unique, 1 to kMaxJointNameLength bytes, free of spaces and control characters
/// and not a lone brace, at most 6 distinct channels per joint, finite offsets. nullopt when
/// fine.
std::optional<TextError> check_bvh_hierarchy(const BvhClip& clip);

/// check_bvh_hierarchy, plus: frame_count in [0, kMaxBvhFrameCount], a positive finite
/// frame time, motion sized frame_count * channel_count() and every value finite.
std::optional<TextError> check_bvh_clip(const BvhClip& clip);

/// platform::write_bvh_header of the clip's joints, frame count and frame time (LF endings, tab
/// indentation). The frame count is right-aligned in frames_field_width characters (0: no
/// padding), the frame time unpadded; out_frames_field_offset, when given, receives the offset
/// in out of the count field (padding and digits, just after "Frames: "). Fails, leaving out
/// unchanged, when check_bvh_hierarchy fails, the frame count is outside [0,
/// kMaxBvhFrameCount] or the frame time is not positive and finite.
std::optional<TextError> write_bvh_header(const BvhClip& clip, std::string& out, int frames_field_width = 0,
                                          std::size_t* out_frames_field_offset = nullptr);

/// Appends the whole clip (header with unpadded fields, then every frame line,
/// platform::write_bvh_frame); fails,
/// leaving out unchanged, when check_bvh_clip fails.
std::optional<TextError> write_bvh(const BvhClip& clip, std::string& out);

/// Writes the clip to a file (replacing it); fails when check_bvh_clip fails or the file
/// cannot be written.
std::optional<TextError> write_bvh_file(const std::filesystem::path& path, const BvhClip& clip);

}  // namespace sparsecap::tools
