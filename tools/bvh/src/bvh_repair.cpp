// Repair of a cut BVH take (bvh_repair.h).
#include "sparsecap/tools/bvh_repair.h"

#include <cerrno>
#include <cstring>
#include <fstream>
#include <iterator>
#include <string>
#include <string_view>

#include <fcntl.h>
#include <unistd.h>

#include "sparsecap/platform/text_file.h"

#include "sparsecap/tools/bvh.h"

namespace sparsecap::tools {
namespace {

/// [begin, end) of the line starting at pos, end before CR LF / LF; next is past the LF.
struct Line {
  std::size_t begin = 0, end = 0, next = 0;
};
Line line_at(std::string_view text, std::size_t pos) {
  Line l;
  l.begin = pos;
  const std::size_t lf = text.find('\n', pos);
  l.next = lf == std::string_view::npos ? text.size() : lf + 1;
  l.end = lf == std::string_view::npos ? text.size() : lf;
  if (l.end > l.begin && text[l.end - 1] == '\r') --l.end;
  return l;
}

std::string_view trimmed(std::string_view s) {
  const std::size_t a = s.find_first_not_of(" \t\v\f");
  if (a == std::string_view::npos) return {};
  return s.substr(a, s.find_last_not_of(" \t\v\f") - a + 1);
}

TextError io_error(const std::filesystem::path& path, const char* what) {
  return TextError{0, std::string(what) + " " + path.string() + ": " + std::strerror(errno)};
}

}  // namespace

std::optional<TextError> repair_bvh_take(const std::filesystem::path& path, BvhRepairReport* out_report) {
  BvhRepairReport report;
  std::string text;
  {
    std::ifstream in(path, std::ios::binary);
    if (!in) return io_error(path, "cannot open");
    text.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
    if (in.bad()) return io_error(path, "cannot read");
  }
  BvhReadOptions options;
  options.trust_frame_lines = true;
  const BvhReadResult read = read_bvh(text, options);
  if (!read.ok()) return read.error;
  report.header_frame_count = read.header_frame_count;
  report.frame_lines = read.clip.frame_count;

  // The Frames: field (what follows "Frames:" on its line) and the end of the last complete
  // frame line, found the way the reader found them: MOTION, Frames:, Frame Time:, then the
  // frame lines, the blank ones skipped; only the last line can be incomplete.
  std::size_t pos = 0, field_begin = 0, field_end = 0, motion_end = std::string::npos;
  int stage = 0;  // 0 before MOTION, 1 before Frames:, 2 before Frame Time:, 3 frame lines
  std::int64_t frames_seen = 0;
  std::size_t complete_end = 0;
  while (pos < text.size()) {
    const Line l = line_at(text, pos);
    const std::string_view content = trimmed(std::string_view(text).substr(l.begin, l.end - l.begin));
    if (stage == 0 && content == "MOTION") {
      stage = 1;
    } else if (stage == 1 && !content.empty()) {
      const std::size_t at = text.find("Frames:", l.begin);
      if (at == std::string::npos || at >= l.end) return TextError{0, "no Frames: line after MOTION"};
      field_begin = at + 7;
      field_end = l.end;
      stage = 2;
    } else if (stage == 2 && !content.empty()) {
      stage = 3;
      motion_end = l.next;
      complete_end = l.next;
    } else if (stage == 3 && !content.empty() && frames_seen < report.frame_lines) {
      ++frames_seen;
      complete_end = l.next;
    }
    pos = l.next;
  }
  if (stage != 3 || motion_end == std::string::npos || frames_seen != report.frame_lines) {
    return TextError{0, "the MOTION section is not where the reader found it"};
  }
  // A complete last line without its LF keeps its bytes (the reader took it whole).
  report.dropped_tail_bytes = text.size() - complete_end;
  const std::string count = std::to_string(report.frame_lines);
  const std::size_t width = field_end - field_begin;
  report.changed = report.header_frame_count != report.frame_lines || report.dropped_tail_bytes > 0;
  if (!report.changed) {
    if (out_report != nullptr) *out_report = report;
    return std::nullopt;
  }

  if (count.size() + 1 <= width) {
    // In place: the incomplete tail first, then the count, right-aligned in the field's width
    // (one short write inside one block), each synced: a cut between the steps leaves a file
    // that a reader trusting its lines reads whole, and running the repair again finishes it.
    report.in_place = true;
    const int fd = ::open(path.c_str(), O_WRONLY | O_CLOEXEC);
    if (fd < 0) return io_error(path, "cannot open for writing");
    const std::string field = std::string(width - count.size(), ' ') + count;
    bool ok = true;
    if (report.dropped_tail_bytes > 0) ok = ::ftruncate(fd, static_cast<off_t>(complete_end)) == 0 && ::fsync(fd) == 0;
    ok = ok &&
         ::pwrite(fd, field.data(), field.size(), static_cast<off_t>(field_begin)) ==
             static_cast<ssize_t>(field.size()) &&
         ::fsync(fd) == 0;
    const TextError failure = io_error(path, "cannot rewrite");
    ::close(fd);
    if (!ok) return failure;
  } else {
    // A field too narrow for the count: a repaired copy beside the file, renamed over it.
    const std::string repaired =
        text.substr(0, field_begin) + " " + count + text.substr(field_end, complete_end - field_end);
    std::filesystem::path temp = path;
    temp += ".repair-" + std::to_string(::getpid());
    const int fd = ::open(temp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    if (fd < 0) return io_error(temp, "cannot create");
    const bool ok = platform::write_all(fd, repaired.data(), repaired.size()) && ::fsync(fd) == 0;
    const TextError failure = io_error(temp, "cannot write");
    ::close(fd);
    if (!ok || ::rename(temp.c_str(), path.c_str()) != 0) {
      const TextError why = ok ? io_error(path, "cannot replace") : failure;
      std::filesystem::remove(temp);
      return why;
    }
    const std::filesystem::path dir = path.has_parent_path() ? path.parent_path() : std::filesystem::path(".");
    if (const int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC); dfd >= 0) {
      (void)::fsync(dfd);  // the rename itself
      ::close(dfd);
    }
  }
  if (out_report != nullptr) *out_report = report;
  return std::nullopt;
}

}  // namespace sparsecap::tools
