// The accuracy benchmark (shared/docs/evaluation.md): test clips become simulated tracker
// recordings, are calibrated exactly as a live session would be, and are reconstructed by
// every method and sensor setup; the reconstructions are scored against ground truth.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "sparsecap/core/blob.h"
#include "sparsecap/core/reconstructor.h"
#include "sparsecap/eval/eval_take.h"
#include "sparsecap/eval/metrics.h"

namespace sparsecap::eval {

/// One row of the result table.
struct EvalRow {
  std::string method;
  int sensors = 5;
  std::string test;
  std::string clip;  ///< "all" for the aggregate of the set
  Metrics metrics;
  double time_p50_us = 0, time_p99_us = 0;
  /// Per-clip rows: MPJPE of every scored frame, cm (for the plot).
  std::vector<float> frame_error_cm;
  /// Per-clip rows with EvalRunOptions::keep_positions: every scored frame's joint world
  /// positions, reconstructed and true (metres), and the clip's rate (the report's playback).
  std::vector<std::vector<Vec3>> frame_positions, frame_truth;
  double rate_hz = 0.0;
};

struct EvalRunOptions {
  std::vector<ReconstructionMethod> methods;
  std::vector<int> sensor_counts{5};
  ReconstructorConfig base{};
  /// Write each reconstruction as BVH into this folder ("" = none).
  std::string out_dir;
  /// Keep the joint positions of every scored frame in the per-clip rows (--report).
  bool keep_positions = false;
};

/// Reconstructs every take with every method and setup; rows per clip and per set ("all").
std::vector<EvalRow> run_evaluation(const BlobView& blob, const std::vector<EvalTake>& takes,
                                    const EvalRunOptions& options);

}  // namespace sparsecap::eval
