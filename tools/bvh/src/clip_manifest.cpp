#include "sparsecap/tools/clip_manifest.h"

#include <array>
#include <cmath>
#include <cstdint>
#include <set>

#include "sparsecap/core/limits.h"
#include "sparsecap/tools/bvh_pose.h"
#include "text_scan.h"

namespace sparsecap::tools {
namespace {

enum Column : std::uint8_t {
  kPath,
  kCmuSubject,
  kCmuTrial,
  kTrialIdNote,
  kCategory,
  kDescription,
  kFrames,
  kHeaderFps,
  kTrueFps,
  kFrame0IsTpose,
  kJoints,
  kRoot,
  kSourceRepo,
  kSourceCommit,
  kSourcePath,
  kColumnCount
};

struct ColumnSpec {
  const char* name;
  bool required;
};

constexpr std::array<ColumnSpec, kColumnCount> kColumns = {{
    {"path", true},
    {"cmu_subject", false},
    {"cmu_trial", false},
    {"trial_id_note", false},
    {"category", false},
    {"description", false},
    {"frames", true},
    {"header_fps", true},
    {"true_fps", true},
    {"frame0_is_tpose", true},
    {"joints", true},
    {"root", true},
    {"source_repo", false},
    {"source_commit", false},
    {"source_path", false},
}};

std::vector<std::string_view> split_tabs(std::string_view line) {
  std::vector<std::string_view> fields;
  std::size_t start = 0;
  while (true) {
    const std::size_t tab = line.find('\t', start);
    fields.push_back(line.substr(start, tab == std::string_view::npos ? std::string_view::npos : tab - start));
    if (tab == std::string_view::npos) return fields;
    start = tab + 1;
  }
}

/// Reads one row's fields into an entry; the first failure goes to out_error.
class RowReader {
 public:
  RowReader(const std::vector<std::string_view>& fields, const std::array<int, kColumnCount>& positions, int line)
      : fields_(fields), positions_(positions), line_(line) {}

  std::string_view text(Column c) const {
    const int p = positions_[c];
    return p < 0 ? std::string_view{} : fields_[static_cast<std::size_t>(p)];
  }

  bool whole_number(Column c, std::int64_t low, std::int64_t high, int& out) {
    if (positions_[c] < 0) return true;
    std::int64_t value = 0;
    if (!detail::parse_int64(text(c), value) || value < low || value > high) {
      return fail(c, "a whole number from " + std::to_string(low) + " to " + std::to_string(high));
    }
    out = static_cast<int>(value);
    return true;
  }

  bool positive_number(Column c, double& out) {
    double value = 0.0;
    if (detail::parse_double(text(c), value) != detail::NumberStatus::ok || !(value > 0.0)) {
      return fail(c, "a positive number");
    }
    out = value;
    return true;
  }

  bool yes_no(Column c, bool& out) {
    if (text(c) == "yes" || text(c) == "no") {
      out = text(c) == "yes";
      return true;
    }
    return fail(c, "yes or no");
  }

  std::optional<TextError> error;

 private:
  bool fail(Column c, const std::string& expected) {
    error = TextError{line_, "column " + std::string(kColumns[c].name) + ": expected " + expected + ", found " +
                                 detail::quote(text(c))};
    return false;
  }

  const std::vector<std::string_view>& fields_;
  const std::array<int, kColumnCount>& positions_;
  int line_;
};

ClipManifestResult failure(int line, std::string message) {
  ClipManifestResult result;
  result.error = TextError{line, std::move(message)};
  return result;
}

}  // namespace

std::string_view ClipManifestEntry::family() const {
  const std::string_view p = path;
  return p.substr(0, p.find('/'));
}

BvhReadOptions ClipManifestEntry::read_options() const {
  BvhReadOptions options;
  options.fps_override = true_fps;
  options.drop_first_frame = frame0_is_tpose;
  return options;
}

float ClipManifestEntry::metres_per_unit() const { return guess_metres_per_unit(path); }

const ClipManifestEntry* ClipManifest::find(std::string_view path) const {
  for (const ClipManifestEntry& entry : clips) {
    if (entry.path == path) return &entry;
  }
  return nullptr;
}

ClipManifestResult parse_clip_manifest(std::string_view text, const std::filesystem::path& folder) {
  ClipManifestResult result;
  result.manifest.folder = folder;
  std::array<int, kColumnCount> positions;
  positions.fill(-1);
  std::size_t header_fields = 0;
  bool have_header = false;
  std::set<std::string, std::less<>> paths;
  int line = 0;
  std::size_t pos = 0;
  while (pos < text.size()) {
    ++line;
    std::size_t end = text.find('\n', pos);
    if (end == std::string_view::npos) end = text.size();
    std::string_view row = text.substr(pos, end - pos);
    pos = end + 1;
    if (!row.empty() && row.back() == '\r') row.remove_suffix(1);
    if (row.find_first_not_of(" \t") == std::string_view::npos) continue;
    const std::vector<std::string_view> fields = split_tabs(row);

    if (!have_header) {
      have_header = true;
      header_fields = fields.size();
      for (std::size_t f = 0; f < fields.size(); ++f) {
        for (std::size_t c = 0; c < kColumns.size(); ++c) {
          if (fields[f] != kColumns[c].name) continue;
          if (positions[c] >= 0) return failure(line, "column " + std::string(kColumns[c].name) + " appears twice");
          positions[c] = static_cast<int>(f);
        }
      }
      for (std::size_t c = 0; c < kColumns.size(); ++c) {
        if (kColumns[c].required && positions[c] < 0) {
          return failure(line, "expected a column named " + std::string(kColumns[c].name) + " in the header line");
        }
      }
      continue;
    }

    if (fields.size() != header_fields) {
      return failure(line, "expected " + std::to_string(header_fields) +
                               " tab-separated fields (as in the header), found " + std::to_string(fields.size()));
    }
    RowReader reader(fields, positions, line);
    ClipManifestEntry entry;
    entry.line = line;
    entry.path = std::string(reader.text(kPath));
    if (entry.path.empty()) return failure(line, "column path: expected a file path, found an empty field");
    if (!paths.insert(entry.path).second) return failure(line, "duplicate path " + detail::quote(entry.path));
    entry.file = folder / entry.path;
    const bool parsed = reader.whole_number(kCmuSubject, 0, 1'000'000, entry.cmu_subject) &&
                        reader.whole_number(kCmuTrial, 0, 1'000'000, entry.cmu_trial) &&
                        reader.whole_number(kFrames, 0, kMaxBvhFrameCount, entry.frames) &&
                        reader.positive_number(kHeaderFps, entry.header_fps) &&
                        reader.positive_number(kTrueFps, entry.true_fps) &&
                        reader.yes_no(kFrame0IsTpose, entry.frame0_is_tpose) &&
                        reader.whole_number(kJoints, 1, kMaxJoints, entry.joints);
    if (!parsed) {
      result.error = reader.error;
      return result;
    }
    entry.trial_id_note = std::string(reader.text(kTrialIdNote));
    entry.category = std::string(reader.text(kCategory));
    entry.description = std::string(reader.text(kDescription));
    entry.root = std::string(reader.text(kRoot));
    if (entry.root.empty()) return failure(line, "column root: expected the root joint's name, found an empty field");
    entry.source_repo = std::string(reader.text(kSourceRepo));
    entry.source_commit = std::string(reader.text(kSourceCommit));
    entry.source_path = std::string(reader.text(kSourcePath));
    result.manifest.clips.push_back(std::move(entry));
  }
  if (!have_header)
    return failure(line == 0 ? 1 : line, "expected a header line with column names, found an empty file");
  return result;
}

ClipManifestResult read_clip_manifest(const std::filesystem::path& manifest_path) {
  std::string text;
  if (const std::optional<std::string> reason = detail::read_whole_file(manifest_path, text)) {
    return failure(0, *reason);
  }
  return parse_clip_manifest(text, manifest_path.parent_path());
}

}  // namespace sparsecap::tools
