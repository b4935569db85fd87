// An offline capture session: a tracker recording is calibrated from its T-pose hold (found by
// the same TPoseDetector a live session uses) and turned into the reconstructor's input frames.
// Shared by `sparsecap replay` and `sparsecap-tool eval` (tools/eval), so both see identical
// input. Allocates (the frames, error text), never throws.
#pragma once

#include <limits>
#include <optional>
#include <string>
#include <vector>

#include "sparsecap/core/blob.h"
#include "sparsecap/core/calibration.h"
#include "sparsecap/core/reconstructor.h"
#include "sparsecap/core/tpose_detector.h"
#include "sparsecap/core/tracker_sample.h"

namespace sparsecap::replay {

struct CalibratedSession {
  Calibration calibration{};
  CalibrationQuality quality{};
  /// Which of the blob's calibration poses the hold matched best (0 = the first).
  int calibration_pose_index = 0;
  /// Time at which the detector completed the T-pose hold.
  double calibrated_at_s = 0.0;
  /// One reconstructor input per recording step (the T-pose hold included).
  std::vector<SensorFrame> frames;
};

/// When to calibrate: hands-free (the first hold the detector finds), or on demand at given
/// times (TPoseDetector::request_calibration).
struct CalibrationTiming {
  /// Finite: calibrate from the still T-pose window that ends at or after this time (within
  /// the detector's on_demand_wait_s).
  double calibrate_at_s = std::numeric_limits<double>::quiet_NaN();
  /// Finite (with calibrate_at_s): use only an arms-down hold that holds this time.
  double arms_down_at_s = std::numeric_limits<double>::quiet_NaN();
};

/// Detects the T-pose hold in frames (tracker frame, set order), calibrates, and maps every step
/// through the calibration. Fails (nullopt, *out_error says why: the best candidate window's
/// failing check, sensor, value and limit) when no T-pose hold is found or the calibration
/// fails its quality checks.
/// options: the detector's (and its calibration's) options, e.g. a surveyed mark.
std::optional<CalibratedSession> calibrate_session(const BlobView& blob, const std::vector<TrackerFrame>& frames,
                                                   std::string* out_error, const TPoseDetectorOptions& options = {},
                                                   const CalibrationTiming& timing = {});

}  // namespace sparsecap::replay
