// The clips.tsv manifest of the shared motion capture folder: one row per BVH clip with its
// frame count, true frame rate, T-pose flag, joint count and root name.
//
// Columns are found by the names in the header line, not by position. Required: path, frames,
// header_fps, true_fps, frame0_is_tpose, joints, root. Optional (empty or 0 when absent):
// cmu_subject, cmu_trial, trial_id_note, category, description, source_repo, source_commit,
// source_path. Other columns are ignored.
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "sparsecap/tools/bvh.h"
#include "sparsecap/tools/text_error.h"

namespace sparsecap::tools {

/// One row of clips.tsv.
struct ClipManifestEntry {
  /// As written in the manifest: relative to the manifest's folder, '/'-separated.
  std::string path;
  /// The manifest's folder joined with path.
  std::filesystem::path file;
  /// CMU subject and trial numbers (0 when the column is absent).
  int cmu_subject = 0;
  int cmu_trial = 0;
  /// How the trial id was found, CMU's category and description (free text).
  std::string trial_id_note;
  std::string category;
  std::string description;
  /// Frames: count of the file header (a T-pose frame 0 included).
  int frames = 0;
  /// The rate the header's Frame Time gives.
  double header_fps = 0.0;
  /// The real capture rate; differs from header_fps where the header is wrong.
  double true_fps = 0.0;
  /// True when file frame 0 is a synthetic T-pose rather than captured motion.
  bool frame0_is_tpose = false;
  /// ROOT and JOINT entries of the hierarchy (End Sites not counted).
  int joints = 0;
  /// Name of the ROOT joint.
  std::string root;
  /// Where the file was published: repository, commit and path in it.
  std::string source_repo;
  std::string source_commit;
  std::string source_path;
  /// Line of the row in the manifest.
  int line = 0;

  /// The first path component, such as "cmu-daz".
  std::string_view family() const;
  /// Read options that make a clip what the manifest says it is: fps_override = true_fps,
  /// drop_first_frame = frame0_is_tpose.
  BvhReadOptions read_options() const;
  /// guess_metres_per_unit(path).
  float metres_per_unit() const;
};

/// The rows of one manifest.
struct ClipManifest {
  /// Folder the rows' paths are relative to.
  std::filesystem::path folder;
  std::vector<ClipManifestEntry> clips;

  /// The row whose path is exactly path, or nullptr.
  const ClipManifestEntry* find(std::string_view path) const;
};

/// What reading a manifest returns: the manifest, or the first error.
struct [[nodiscard]] ClipManifestResult {
  /// Meaningful only when ok().
  ClipManifest manifest;
  /// The first error, with its line; nullopt on success.
  std::optional<TextError> error;

  /// True when the manifest was read.
  bool ok() const { return !error.has_value(); }
};

/// Parses manifest text (LF or CRLF; blank lines ignored) whose paths are relative to folder.
/// Fails with the line number on an empty file, a missing required or duplicated column, a
/// row with a different number of fields than the header, an empty or duplicate path, or a
/// value that does not parse: frames and cmu_subject/cmu_trial (non-negative integers),
/// header_fps/true_fps (positive numbers), frame0_is_tpose (yes or no), joints (1 to
/// kMaxJoints).
ClipManifestResult parse_clip_manifest(std::string_view text, const std::filesystem::path& folder);

/// Reads and parses the manifest file; paths are relative to its folder. Fails also when the
/// file cannot be read (line 0).
ClipManifestResult read_clip_manifest(const std::filesystem::path& manifest_path);

}  // namespace sparsecap::tools
