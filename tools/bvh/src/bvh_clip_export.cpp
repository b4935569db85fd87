// A BvhClip written through the one BVH writer (platform/bvh_writer.h): the clip's checks, then
// the platform header and frame lines. No BVH formatting of its own.
#include <cmath>
#include <string>

#include "sparsecap/platform/bvh_writer.h"
#include "sparsecap/platform/text_file.h"
#include "sparsecap/tools/bvh.h"

namespace sparsecap::tools {

std::optional<TextError> check_bvh_hierarchy(const BvhClip& clip) { return platform::check_bvh_hierarchy(clip.joints); }

std::optional<TextError> check_bvh_clip(const BvhClip& clip) {
  if (std::optional<TextError> error = check_bvh_hierarchy(clip)) return error;
  if (clip.frame_count < 0 || clip.frame_count > kMaxBvhFrameCount) {
    return TextError{0, "frame count must be 0 to " + std::to_string(kMaxBvhFrameCount) + ", found " +
                            std::to_string(clip.frame_count)};
  }
  if (!(clip.frame_time_s > 0.0) || !std::isfinite(clip.frame_time_s)) {
    return TextError{0, "frame time must be positive and finite"};
  }
  const auto expected = static_cast<std::uint64_t>(clip.frame_count) * static_cast<std::uint64_t>(clip.channel_count());
  if (clip.motion.size() != expected) {
    return TextError{0, "motion holds " + std::to_string(clip.motion.size()) + " values; frames x channels is " +
                            std::to_string(expected)};
  }
  for (std::size_t i = 0; i < clip.motion.size(); ++i) {
    if (!std::isfinite(clip.motion[i])) {
      const std::size_t columns = static_cast<std::size_t>(clip.channel_count());
      return TextError{
          0, "frame " + std::to_string(i / columns) + " channel " + std::to_string(i % columns) + " is not finite"};
    }
  }
  return std::nullopt;
}

std::optional<TextError> write_bvh_header(const BvhClip& clip, std::string& out, int frames_field_width,
                                          std::size_t* out_frames_field_offset) {
  platform::BvhHeaderFields fields;
  if (std::optional<TextError> error =
          platform::write_bvh_header(clip.joints, clip.frame_count, clip.frame_time_s,
                                     platform::BvhFieldWidths{frames_field_width, 0}, out, &fields)) {
    return error;
  }
  if (out_frames_field_offset != nullptr) *out_frames_field_offset = fields.frames_offset;
  return std::nullopt;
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
