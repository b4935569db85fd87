// The accuracy benchmark (shared/docs/evaluation.md): test clips become simulated tracker
// recordings, are calibrated exactly as a live session would be, and are reconstructed by
// every method and sensor setup; the reconstructions are scored against ground truth.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "metrics.h"
#include "sparsecap/core/blob.h"
#include "sparsecap/core/reconstructor.h"

namespace sparsecap::eval {

/// One test clip prepared for reconstruction: calibrated input frames (model frame, database
/// size) and the ground truth in the same frame, one entry per time step.
struct EvalTake {
  std::string name;
  std::string set_name;  ///< "A", "B", or the manifest glob it came from
  double rate_hz = 60.0;
  std::vector<SensorFrame> frames;
  std::vector<FrameJoints> truth;
  /// Steps before this one are the holds and blends before the motion (the arms-down hold, when
  /// simulated, and the T-pose hold): reconstructed, not scored.
  std::size_t first_scored = 0;
};

/// A sensor setup: which sensors of the blob's set are worn.
struct SensorSetup {
  int count = 5;
  std::uint32_t mask = 0x1f;
};

/// The paper's setups within a sensor set: 5 = every sensor up to five, 3 = pelvis + hands,
/// 1 = right hand (with the pelvis kept for the heading: a lone hand tracker cannot place the
/// body; documented in docs/results.md). Fails (empty) when the set lacks the sensors.
SensorSetup sensor_setup(const SensorSet& set, int count);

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

/// Ground truth joints of a pose (world positions by FK, local rotations).
FrameJoints frame_joints(const Skeleton& skeleton, const Pose& pose);

}  // namespace sparsecap::eval

namespace sparsecap::eval {

/// A take whose sensors report their joints exactly (no mounting offsets, noise or
/// calibration): the ceiling of what the methods can do, and a check of the pipeline itself.
EvalTake perfect_sensor_take(const Skeleton& skeleton, const SensorSet& set, const std::vector<Pose>& poses,
                             double rate_hz, std::string name, std::string set_name);

}  // namespace sparsecap::eval

#include "sparsecap/sim/sensor_simulator.h"

namespace sparsecap::eval {

/// A simulated take: the clip (resampled to rate_hz) played by a simulated performer wearing the
/// blob's sensor set, the recording calibrated through replay::calibrate_session exactly as a
/// live session would, and the ground truth mapped into the calibrated frame at database size.
/// Throws std::runtime_error naming the clip when the simulation or the calibration fails.
/// With a mark protocol the simulation's options.tpose_on_mark is forced on and the
/// calibration is given the room's mark (sim::mark_frame).
/// out_recording, when given, receives the simulated recording (for --sensors-out).
/// How a simulated session calibrates (docs/results.md, "Calibration protocols").
enum class CalibrationProtocol {
  /// Nothing known: facing, position and body scale fitted from the T-pose alone.
  kFree,
  /// The performer holds the T-pose on a surveyed floor mark, facing the marked way
  /// (SimulationOptions::tpose_on_mark); the body scale is fitted.
  kMark,
  /// On the mark, and the performer's body scale is measured (given, not fitted).
  kMarkKnownScale,
};

/// Parses "free", "mark" or "mark-known-scale"; false for anything else.
bool parse_calibration_protocol(const std::string& text, CalibrationProtocol* out);
const char* to_string(CalibrationProtocol protocol);

EvalTake simulated_take(const BlobView& blob, const sim::SimulationSource& source, double rate_hz,
                        const sim::SimulationOptions& options, std::string name, std::string set_name,
                        sim::Recording* out_recording = nullptr,
                        CalibrationProtocol protocol = CalibrationProtocol::kFree,
                        const CalibrationOptions& calibration = {});

}  // namespace sparsecap::eval
