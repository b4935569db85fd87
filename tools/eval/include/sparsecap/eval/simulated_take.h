// A test clip played by a simulated performer and calibrated as a live session would be.
#pragma once

#include <string>

#include "sparsecap/core/blob.h"
#include "sparsecap/core/calibration.h"
#include "sparsecap/eval/eval_take.h"
#include "sparsecap/sim/recording.h"
#include "sparsecap/sim/sensor_simulator.h"

namespace sparsecap::eval {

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

/// A simulated take: the clip (resampled to rate_hz) played by a simulated performer wearing the
/// blob's sensor set, the recording calibrated through replay::calibrate_session exactly as a
/// live session would, and the ground truth mapped into the calibrated frame at database size.
/// Throws std::runtime_error naming the clip when the simulation or the calibration fails.
/// With a mark protocol the simulation's options.tpose_on_mark is forced on and the
/// calibration is given the room's mark (sim::mark_frame).
/// out_recording, when given, receives the simulated recording (for --sensors-out).
EvalTake simulated_take(const BlobView& blob, const sim::SimulationSource& source, double rate_hz,
                        const sim::SimulationOptions& options, std::string name, std::string set_name,
                        sim::Recording* out_recording = nullptr,
                        CalibrationProtocol protocol = CalibrationProtocol::kFree,
                        const CalibrationOptions& calibration = {});

}  // namespace sparsecap::eval
