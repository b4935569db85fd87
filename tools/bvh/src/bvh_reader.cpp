// BVH reader: a token scanner for the hierarchy and the header, a line scanner for the motion.
#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "sparsecap/core/limits.h"
#include "sparsecap/tools/bvh.h"
#include "text_scan.h"

namespace sparsecap::tools {

using detail::iequals;
using detail::is_blank;
using detail::is_space;
using detail::NumberStatus;
using detail::quote;

namespace {

constexpr const char* kChannelNameList = "Xposition, Yposition, Zposition, Xrotation, Yrotation or Zrotation";

/// A whitespace-separated word and the line it starts on; empty text at end of file.
struct Token {
  std::string_view text;
  int line = 0;
  bool at_end() const { return text.empty(); }
};

/// Splits text into tokens, counting lines (LF ends a line; CR is whitespace).
class Scanner {
 public:
  explicit Scanner(std::string_view text) : text_(text) {}

  Token peek() {
    skip_space();
    if (pos_ >= text_.size()) return {{}, end_line()};
    std::size_t end = pos_;
    while (end < text_.size() && !is_space(text_[end])) ++end;
    return {text_.substr(pos_, end - pos_), line_};
  }

  Token next() {
    const Token token = peek();
    pos_ += token.text.size();
    return token;
  }

  /// Skips the rest of the current line; returns the first non-blank word left on it, if any
  /// (then nothing is skipped).
  std::optional<Token> skip_rest_of_line() {
    while (pos_ < text_.size() && is_blank(text_[pos_])) ++pos_;
    if (pos_ < text_.size() && text_[pos_] != '\n') return peek();
    if (pos_ < text_.size()) {
      ++pos_;
      ++line_;
    }
    return std::nullopt;
  }

  std::size_t position() const { return pos_; }
  int line() const { return line_; }

  /// Number of the file's last line; a final LF ends that line rather than opening another.
  int end_line() const { return (!text_.empty() && text_.back() == '\n') ? line_ - 1 : line_; }

 private:
  void skip_space() {
    while (pos_ < text_.size() && is_space(text_[pos_])) {
      if (text_[pos_] == '\n') ++line_;
      ++pos_;
    }
  }

  std::string_view text_;
  std::size_t pos_ = 0;
  int line_ = 1;
};

std::size_t count_words(std::string_view row) {
  std::size_t words = 0;
  for (std::size_t k = 0; k < row.size(); ++k) {
    if (!is_blank(row[k]) && (k == 0 || is_blank(row[k - 1]))) ++words;
  }
  return words;
}

std::string found(const Token& token) { return token.at_end() ? "end of file" : quote(token.text); }

bool is_keyword(std::string_view word) {
  for (const char* keyword : {"HIERARCHY", "ROOT", "JOINT", "End", "Site", "OFFSET", "CHANNELS", "MOTION", "{", "}"}) {
    if (iequals(word, keyword)) return true;
  }
  return false;
}

/// One joint whose closing brace has not been read yet.
struct OpenJoint {
  int index = 0;
  int line = 0;  ///< line of its ROOT or JOINT keyword
};

/// Reads one file. Every parse_* method returns false after recording the first error.
class BvhParser {
 public:
  BvhParser(std::string_view text, const BvhReadOptions& options, BvhReadResult& result)
      : text_(text), scanner_(text), options_(options), result_(result), clip_(result.clip) {}

  bool parse() {
    return check_options() && parse_hierarchy() && parse_motion_header() && parse_motion_lines() && apply_options();
  }

 private:
  bool fail(int line, std::string message) {
    result_.error = TextError{line, std::move(message)};
    return false;
  }

  bool check_options() {
    if (!(options_.fps_override >= 0.0) || !std::isfinite(options_.fps_override)) {
      return fail(0, "the frame rate override must be a positive number (or 0 for the header's)");
    }
    if (options_.skip_leading_frames < 0) return fail(0, "the number of leading frames to skip must not be negative");
    return true;
  }

  /// Consumes the next token, which must be keyword (case-insensitive).
  bool expect(std::string_view keyword, std::string_view context) {
    const Token token = scanner_.next();
    if (iequals(token.text, keyword)) return true;
    return fail(token.line,
                "expected '" + std::string(keyword) + "' " + std::string(context) + ", found " + found(token));
  }

  std::string joint_label(int j) const { return "joint " + quote(clip_.joints[static_cast<std::size_t>(j)].name); }

  bool parse_hierarchy() {
    if (!expect("HIERARCHY", "at the start of the file")) return false;
    const Token root = scanner_.next();
    if (!iequals(root.text, "ROOT")) return fail(root.line, "expected 'ROOT' after HIERARCHY, found " + found(root));
    std::vector<OpenJoint> open;
    if (!parse_joint_head(root, -1, open)) return false;
    while (!open.empty()) {
      const Token token = scanner_.next();
      const OpenJoint& current = open.back();
      if (iequals(token.text, "JOINT")) {
        if (!parse_joint_head(token, current.index, open)) return false;
      } else if (iequals(token.text, "End")) {
        if (!parse_end_site(token, current.index)) return false;
      } else if (token.text == "}") {
        open.pop_back();
      } else {
        std::string message = token.at_end() ? "unexpected end of file: " : "";
        message += "expected 'JOINT', 'End Site' or '}' closing " + joint_label(current.index) + " (opened on line " +
                   std::to_string(current.line) + "), found " + found(token);
        return fail(token.line, message);
      }
    }
    return true;
  }

  /// Reads "NAME { OFFSET x y z [CHANNELS n ...]" after a ROOT or JOINT keyword and opens the joint.
  bool parse_joint_head(const Token& keyword, int parent, std::vector<OpenJoint>& open) {
    const std::string kind(keyword.text);
    const Token name = scanner_.peek();
    if (name.at_end()) return fail(name.line, "unexpected end of file: expected a joint name after " + kind);
    if (name.line != keyword.line || name.text == "{" || name.text == "}") {
      return fail(keyword.line, "expected a joint name after " + kind + " on the same line, found " + found(name));
    }
    scanner_.next();
    if (name.text.size() > static_cast<std::size_t>(kMaxJointNameLength)) {
      return fail(name.line, "joint name " + quote(name.text) + " is " + std::to_string(name.text.size()) +
                                 " bytes long; at most " + std::to_string(kMaxJointNameLength) + " are allowed");
    }
    for (const char c : name.text) {
      if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f) {
        return fail(name.line, "joint name " + quote(name.text) + " contains a control character");
      }
    }
    if (clip_.joints.size() >= static_cast<std::size_t>(kMaxJoints)) {
      return fail(keyword.line, "too many joints: at most " + std::to_string(kMaxJoints) + " are allowed");
    }
    for (std::size_t j = 0; j < clip_.joints.size(); ++j) {
      if (clip_.joints[j].name == name.text) {
        return fail(name.line, "duplicate joint name " + quote(name.text) + " (first declared on line " +
                                   std::to_string(joint_lines_[j]) + ")");
      }
    }
    const Token after_name = scanner_.peek();
    if (!after_name.at_end() && after_name.line == name.line && after_name.text != "{") {
      return fail(after_name.line, "expected '{' after joint name " + quote(name.text) + ", found " +
                                       found(after_name) + " (a joint name is one word)");
    }
    BvhJoint joint;
    joint.name = std::string(name.text);
    joint.parent = parent;
    const int index = static_cast<int>(clip_.joints.size());
    clip_.joints.push_back(std::move(joint));
    joint_lines_.push_back(keyword.line);
    BvhJoint& added = clip_.joints.back();

    if (!expect("{", "after " + kind + " " + added.name)) return false;
    const Token offset = scanner_.next();
    if (!iequals(offset.text, "OFFSET")) {
      return fail(offset.line, "expected 'OFFSET' in " + joint_label(index) + ", found " + found(offset));
    }
    if (!parse_offset(offset, joint_label(index), added.offset)) return false;
    if (iequals(scanner_.peek().text, "CHANNELS")) {
      if (!parse_channels(scanner_.next(), index)) return false;
    }
    open.push_back({index, keyword.line});
    return true;
  }

  /// Reads "Site { OFFSET x y z }" after the word End.
  bool parse_end_site(const Token& end, int joint) {
    BvhJoint& owner = clip_.joints[static_cast<std::size_t>(joint)];
    const Token site = scanner_.peek();
    if (!iequals(site.text, "Site") || site.line != end.line) {
      return fail(end.line, "expected 'Site' after 'End' on the same line, found " + found(site));
    }
    scanner_.next();
    if (owner.has_end_site) {
      return fail(site.line, joint_label(joint) + " already has an End Site; at most one is allowed");
    }
    if (!expect("{", "after End Site")) return false;
    const Token offset = scanner_.next();
    if (!iequals(offset.text, "OFFSET")) {
      return fail(offset.line,
                  "expected 'OFFSET' in the End Site of " + joint_label(joint) + ", found " + found(offset));
    }
    if (!parse_offset(offset, "the End Site of " + joint_label(joint), owner.end_site_offset)) return false;
    owner.has_end_site = true;
    return expect("}", "closing the End Site of " + joint_label(joint));
  }

  /// Reads the three numbers after OFFSET, all on the OFFSET line.
  bool parse_offset(const Token& keyword, const std::string& owner, Vec3& out_offset) {
    for (int axis = 0; axis < 3; ++axis) {
      const Token token = scanner_.peek();
      if (token.at_end())
        return fail(token.line, "unexpected end of file: expected 3 numbers after OFFSET of " + owner);
      if (token.line != keyword.line) {
        return fail(keyword.line, "OFFSET of " + owner + " needs 3 numbers, found " + std::to_string(axis));
      }
      scanner_.next();
      float value = 0.0f;
      const NumberStatus status = detail::parse_float(token.text, value);
      if (status != NumberStatus::ok) return fail_number(token, status, "OFFSET of " + owner);
      out_offset[axis] = value;
    }
    const Token extra = scanner_.peek();
    float ignored = 0.0f;
    if (!extra.at_end() && extra.line == keyword.line && detail::parse_float(extra.text, ignored) == NumberStatus::ok) {
      return fail(extra.line, "OFFSET of " + owner + " takes 3 numbers, found a fourth: " + found(extra));
    }
    return true;
  }

  bool fail_number(const Token& token, NumberStatus status, const std::string& what) {
    switch (status) {
      case NumberStatus::not_finite:
        return fail(token.line, "expected a finite number in " + what + ", found " + found(token));
      case NumberStatus::out_of_range:
        return fail(token.line, "number " + found(token) + " in " + what + " is out of float range");
      default: return fail(token.line, "expected a number in " + what + ", found " + found(token));
    }
  }

  /// Reads "n name..." after CHANNELS: the count and the names on the CHANNELS line.
  bool parse_channels(const Token& keyword, int joint) {
    const Token count_token = scanner_.peek();
    if (count_token.at_end()) {
      return fail(count_token.line, "unexpected end of file: expected the channel count (0 to 6) after CHANNELS");
    }
    if (count_token.line != keyword.line) {
      return fail(keyword.line, "expected the channel count (0 to 6) after CHANNELS, found the end of the line");
    }
    scanner_.next();
    std::int64_t count = 0;
    if (!detail::parse_int64(count_token.text, count)) {
      return fail(count_token.line, "expected the channel count (0 to 6) after CHANNELS, found " + found(count_token));
    }
    if (count < 0 || count > kMaxBvhChannelsPerJoint) {
      return fail(count_token.line, "channel count must be 0 to 6, found " + std::to_string(count));
    }
    std::vector<BvhChannel>& channels = clip_.joints[static_cast<std::size_t>(joint)].channels;
    for (std::int64_t k = 0; k < count; ++k) {
      const Token token = scanner_.peek();
      const std::optional<BvhChannel> channel = parse_bvh_channel(token.text);
      if (!channel) {
        if (token.at_end()) return fail(token.line, "unexpected end of file: expected a channel name after CHANNELS");
        if (token.line != keyword.line || is_keyword(token.text)) {
          return fail(keyword.line, "wrong channel count: CHANNELS says " + std::to_string(count) + " but lists " +
                                        std::to_string(k) + " channel names (found " + found(token) + " next)");
        }
        return fail(token.line, "unknown channel " + found(token) + ": expected " + kChannelNameList);
      }
      if (std::find(channels.begin(), channels.end(), *channel) != channels.end()) {
        return fail(token.line,
                    "channel " + std::string(bvh_channel_name(*channel)) + " listed twice in " + joint_label(joint));
      }
      scanner_.next();
      channels.push_back(*channel);
    }
    const Token extra = scanner_.peek();
    if (!extra.at_end() && extra.line == keyword.line && parse_bvh_channel(extra.text)) {
      return fail(extra.line, "wrong channel count: CHANNELS says " + std::to_string(count) +
                                  " but lists more channel names (found " + found(extra) + ")");
    }
    channel_count_ += static_cast<int>(count);
    return true;
  }

  bool parse_motion_header() {
    const Token motion = scanner_.next();
    if (iequals(motion.text, "ROOT")) return fail(motion.line, "a second ROOT: only one root joint is supported");
    if (!iequals(motion.text, "MOTION")) {
      return fail(motion.line, std::string(motion.at_end() ? "unexpected end of file: " : "") +
                                   "expected 'MOTION' after the hierarchy, found " + found(motion));
    }
    if (!expect("Frames:", "after MOTION")) return false;
    const Token frames = scanner_.next();
    std::int64_t frame_count = 0;
    if (!detail::parse_int64(frames.text, frame_count)) {
      return fail(frames.line, "expected the frame count (a whole number) after Frames:, found " + found(frames));
    }
    if (frame_count < 0 || frame_count > kMaxBvhFrameCount) {
      return fail(frames.line, "frame count must be 0 to " + std::to_string(kMaxBvhFrameCount) + ", found " +
                                   std::to_string(frame_count));
    }
    const Token frame_word = scanner_.next();
    const Token time_word = iequals(frame_word.text, "Frame") ? scanner_.next() : frame_word;
    if (!iequals(frame_word.text, "Frame") || !iequals(time_word.text, "Time:")) {
      return fail(time_word.line, "expected 'Frame Time:' after the frame count, found " + found(time_word));
    }
    const Token time = scanner_.next();
    double frame_time = 0.0;
    const NumberStatus status = detail::parse_double(time.text, frame_time);
    if (status != NumberStatus::ok || !(frame_time > 0.0)) {
      return fail(time.line,
                  "expected the frame time (a positive number of seconds) after Frame Time:, found " + found(time));
    }
    if (const std::optional<Token> extra = scanner_.skip_rest_of_line()) {
      return fail(extra->line, "expected the end of the line after the frame time, found " + found(*extra));
    }
    result_.header_frame_count = frame_count;
    result_.header_frame_time_s = frame_time;
    clip_.frame_time_s = frame_time;
    return true;
  }

  /// Reads one frame per line; blank lines are skipped.
  bool parse_motion_lines() {
    const std::int64_t declared = result_.header_frame_count;
    const auto columns = static_cast<std::size_t>(channel_count_);
    std::size_t pos = scanner_.position();
    int line = scanner_.line();
    std::int64_t frames = 0;
    if (columns == 0) {
      // Frame lines carry nothing, but each is a line: a header may not promise more frames
      // than the file has lines left (one more for a last line without LF).
      const int first_line = line;
      for (; pos < text_.size(); ++pos) {
        if (!is_space(text_[pos]))
          return fail(line, "expected empty frame lines (the hierarchy has no channels), found values");
        if (text_[pos] == '\n') ++line;
      }
      const std::int64_t lines = line - first_line + 1;
      if (declared > lines) {
        return fail(line, "Frames: declares " + std::to_string(declared) + " frames but only " + std::to_string(lines) +
                              " (empty) frame lines follow (the hierarchy has no channels)");
      }
      clip_.frame_count = static_cast<int>(declared);
      return true;
    }
    // Reserve no more than the text left could hold (two bytes a value at the least), so a
    // header lying about its count cannot exhaust memory.
    const std::uint64_t room = (text_.size() - pos) / 2 + columns;
    const std::uint64_t wanted = static_cast<std::uint64_t>(declared) * columns;
    clip_.motion.reserve(static_cast<std::size_t>(std::min(wanted, room)));
    while (pos < text_.size()) {
      std::size_t end = text_.find('\n', pos);
      const bool terminated = end != std::string_view::npos;
      if (!terminated) end = text_.size();
      const std::string_view row = text_.substr(pos, end - pos);
      if (options_.trust_frame_lines && !terminated && !row_is_complete_frame(row)) {
        // A power cut can end the file inside a value ("-" of "-1.5"): the last line, without
        // its LF, is dropped like any incomplete one.
        result_.warnings.push_back("dropped the incomplete last frame line " + std::to_string(line) + " (cut short)");
        break;
      }
      const std::size_t before = clip_.motion.size();
      std::size_t values = 0;
      if (!parse_frame_line(row, line, frames, values)) return false;
      if (values == 0) {
        // blank line
      } else if (values < columns) {
        const bool last_line = text_.find_first_not_of(" \t\r\n\v\f", end) == std::string_view::npos;
        if (!(options_.trust_frame_lines && last_line)) {
          return fail(line, "frame " + std::to_string(frames) + " is incomplete: expected " + std::to_string(columns) +
                                " values, found " + std::to_string(values));
        }
        clip_.motion.resize(before);
        result_.warnings.push_back("dropped the incomplete last frame line " + std::to_string(line) + " (" +
                                   std::to_string(values) + " of " + std::to_string(columns) + " values)");
      } else {
        if (frames >= declared && !options_.trust_frame_lines) {
          return fail(line, "more frame lines than the " + std::to_string(declared) + " that Frames: declares");
        }
        if (frames >= kMaxBvhFrameCount) {
          return fail(line, "more than " + std::to_string(kMaxBvhFrameCount) + " frame lines");
        }
        ++frames;
      }
      pos = terminated ? end + 1 : end;
      ++line;
    }
    if (frames < declared) {
      if (!options_.trust_frame_lines) {
        // line is one past the last line read, which is the last line of the file.
        return fail(line - 1, "unexpected end of file: Frames: declares " + std::to_string(declared) +
                                  " frames but only " + std::to_string(frames) + " frame lines follow (frame " +
                                  std::to_string(frames) + " is missing)");
      }
    }
    if (frames != declared) {
      result_.warnings.push_back("Frames: declares " + std::to_string(declared) + " frames; read the " +
                                 std::to_string(frames) + " complete frame lines instead");
    }
    clip_.frame_count = static_cast<int>(frames);
    return true;
  }

  /// Appends the values of one line to the motion; out_values is how many it held. Fails on a
  /// word that is not a finite float or on more values than channels.
  /// True when row is blank or holds exactly one frame of values that all parse.
  bool row_is_complete_frame(std::string_view row) const {
    std::size_t values = 0;
    for (std::size_t i = 0;;) {
      while (i < row.size() && is_blank(row[i])) ++i;
      if (i == row.size()) break;
      std::size_t end = i;
      while (end < row.size() && !is_blank(row[end])) ++end;
      float value = 0.0f;
      if (detail::parse_float(row.substr(i, end - i), value) != NumberStatus::ok) return false;
      ++values;
      i = end;
    }
    return values == 0 || values == static_cast<std::size_t>(channel_count_);
  }

  bool parse_frame_line(std::string_view row, int line, std::int64_t frame, std::size_t& out_values) {
    const auto columns = static_cast<std::size_t>(channel_count_);
    std::size_t values = 0;
    std::size_t i = 0;
    while (true) {
      while (i < row.size() && is_blank(row[i])) ++i;
      if (i == row.size()) break;
      std::size_t end = i;
      while (end < row.size() && !is_blank(row[end])) ++end;
      const std::string_view word = row.substr(i, end - i);
      if (values == columns) {
        return fail(line, "frame " + std::to_string(frame) + " has too many values: expected " +
                              std::to_string(columns) + ", found " +
                              std::to_string(values + count_words(row.substr(i))));
      }
      float value = 0.0f;
      const NumberStatus status = detail::parse_float(word, value);
      if (status != NumberStatus::ok) {
        return fail_number({word, line}, status,
                           "frame " + std::to_string(frame) + " (channel " + std::to_string(values) + ")");
      }
      clip_.motion.push_back(value);
      ++values;
      i = end;
    }
    out_values = values;
    return true;
  }

  bool apply_options() {
    if (options_.fps_override > 0.0) clip_.frame_time_s = 1.0 / options_.fps_override;
    const int wanted = std::max(options_.skip_leading_frames, options_.drop_first_frame ? 1 : 0);
    const int skipped = std::min(wanted, clip_.frame_count);
    if (skipped > 0) {
      const auto drop = static_cast<std::size_t>(skipped) * static_cast<std::size_t>(channel_count_);
      clip_.motion.erase(clip_.motion.begin(), clip_.motion.begin() + static_cast<std::ptrdiff_t>(drop));
      clip_.frame_count -= skipped;
    }
    clip_.first_file_frame = skipped;
    return true;
  }

  std::string_view text_;
  Scanner scanner_;
  const BvhReadOptions& options_;
  BvhReadResult& result_;
  BvhClip& clip_;
  std::vector<int> joint_lines_;
  int channel_count_ = 0;
};

}  // namespace

std::optional<BvhChannel> parse_bvh_channel(std::string_view name) {
  for (int c = 0; c < 6; ++c) {
    if (iequals(name, bvh_channel_name(static_cast<BvhChannel>(c)))) return static_cast<BvhChannel>(c);
  }
  return std::nullopt;
}

int BvhClip::channel_count() const {
  int count = 0;
  for (const BvhJoint& joint : joints) count += static_cast<int>(joint.channels.size());
  return count;
}

int BvhClip::first_column(int j) const {
  int column = 0;
  for (int k = 0; k < j; ++k) column += static_cast<int>(joints[static_cast<std::size_t>(k)].channels.size());
  return column;
}

std::span<const float> BvhClip::frame(int f) const {
  const auto columns = static_cast<std::size_t>(channel_count());
  return std::span<const float>(motion).subspan(static_cast<std::size_t>(f) * columns, columns);
}

std::span<float> BvhClip::frame(int f) {
  const auto columns = static_cast<std::size_t>(channel_count());
  return std::span<float>(motion).subspan(static_cast<std::size_t>(f) * columns, columns);
}

int BvhClip::find_joint(std::string_view name) const {
  for (std::size_t j = 0; j < joints.size(); ++j) {
    if (joints[j].name == name) return static_cast<int>(j);
  }
  return -1;
}

BvhReadResult read_bvh(std::string_view text, const BvhReadOptions& options) {
  BvhReadResult result;
  BvhParser parser(text, options, result);
  if (!parser.parse()) result.clip = BvhClip{};
  return result;
}

BvhReadResult read_bvh_file(const std::filesystem::path& path, const BvhReadOptions& options) {
  std::string text;
  if (const std::optional<std::string> failure = detail::read_whole_file(path, text)) {
    BvhReadResult result;
    result.error = TextError{0, *failure};
    return result;
  }
  return read_bvh(text, options);
}

}  // namespace sparsecap::tools
