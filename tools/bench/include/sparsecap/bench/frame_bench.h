// The frame benchmark (`sparsecap-tool bench`): per-stage time of the reconstruction pipeline
// on real sensor input, for several database sizes, methods and neighbour counts.
//
// Input: one shared clip played by a simulated performer wearing the database's trackers and
// calibrated on a floor mark, exactly as `sparsecap-tool eval` prepares a test take. Databases:
// baked from shared clips (an even subsample of the requested size, mirrored and at several
// playback speeds when the clips alone are too few), cached as blob files so a second run only
// maps them; or existing blobs. Host-side: allocates and throws freely (std::runtime_error).
#pragma once

#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

namespace sparsecap::bench {

struct FrameBenchOptions {
  /// Manifest of the shared clips (clips.tsv); the clip paths are relative to its folder.
  std::string manifest;
  /// Database sizes to bake (ignored when blobs are given).
  std::vector<std::uint32_t> sizes{10000, 100000, 1000000};
  /// Existing blobs to use instead of baking.
  std::vector<std::string> blobs;
  /// Clips baked into the databases: manifest path globs, and the ones left out (the default
  /// leaves out the test clips of the dev split, docs/results.md).
  std::vector<std::string> train_includes{"cmu-daz/*"};
  std::vector<std::string> train_excludes{"cmu-daz/135/*", "cmu-daz/014/14_37.bvh",
                                          "cmu-daz/salsa-060-061/salsa_07.bvh", "cmu-daz/salsa-060-061/salsa_22.bvh",
                                          "cmu-daz/088/88_11.bvh"};
  /// Where baked databases are kept between runs.
  std::string db_dir = "/tmp/sparsecap-bench-db";
  /// The input clip (manifest path) and the rate it is played at, Hz.
  std::string input_clip = "cmu-daz/135/martial_04.bvh";
  double rate_hz = 60.0;
  /// Methods by short name (method_name) and neighbour counts.
  std::vector<std::string> methods{"ik", "nn", "blend", "linear", "kcca", "krr"};
  std::vector<int> ks{8, 16};
  /// Frames measured per run (after the T-pose hold; the clip repeats when it is shorter).
  int frames = 2000;
  /// kd-tree leaf budget; negative: the reconstructor's default.
  long knn_leaves = -1;
  /// Instruction counting under callgrind (scripts/frame-instructions.sh): instrumentation only
  /// around Reconstructor::step(), no timing of the bench's own (so every clock read inside the
  /// window is one of the reconstructor's stage boundaries).
  bool callgrind = false;
  /// Print progress and the per-run tables.
  bool verbose = true;
};

/// One figure of the JSON output: a stage ("features", "knn", "model", "pose", "filter", "ik",
/// "frame") of one run.
struct StageRow {
  std::string stage, method;
  std::uint32_t db_poses = 0;
  int k = 0;
  double p50_us = 0, p99_us = 0, max_us = 0;
  /// Instructions per frame; negative when not measured.
  double instructions = -1;
};

/// Runs every database x method x k; throws std::runtime_error naming what failed.
std::vector<StageRow> run_frame_bench(const FrameBenchOptions& options);

/// Prints the per-stage table, whole-frame time beside the references (the seed paper's 12.5 ms
/// per frame, the IS-900's 5.6 ms update period) and the growth with database size.
void print_frame_bench(const std::vector<StageRow>& rows, std::FILE* out);

/// The rows as a JSON list of objects with keys stage, method, db_poses, k, p50_us, p99_us,
/// max_us and instructions (null when not measured).
std::string stage_rows_to_json(const std::vector<StageRow>& rows);

}  // namespace sparsecap::bench
