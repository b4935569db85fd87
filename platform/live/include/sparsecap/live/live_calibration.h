// The capture daemon's calibration (docs/run.md, "Calibration" and "Calibrate on demand"): the
// hands-free T-pose hold until the first calibration, then calibrations on demand that replace
// the active one while the daemon runs.
//
// A request (SIGUSR1, the VMC control port, a key) starts a countdown of countdown_s and asks the
// detector at once for a calibration at its end (TPoseDetector::request_calibration(end)): the
// first still T-pose window that ends at or after the end of the countdown, within the
// detector's on_demand_wait_s, with every check of a hands-free hold. Until the detector
// calibrates, the active calibration (if any) keeps mapping the readings; a request that fails
// keeps it (failure() says why) and, with one active, stops feeding the detector. Frames are fed
// to the detector only while no calibration is active or a request is pending. Times are the
// tracker frames' (hal SourceFrame: host receive time, monotonic). Nothing here allocates.
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <string>

#include "sparsecap/core/calibration.h"
#include "sparsecap/core/sensor_set.h"
#include "sparsecap/core/tpose_detector.h"
#include "sparsecap/core/tracker_sample.h"

namespace sparsecap::live {

class LiveCalibration {
 public:
  /// What a frame changed.
  enum class Event : std::uint8_t {
    none,
    calibrated,      ///< a new calibration is active from this frame on (calibration(), number())
    request_failed,  ///< a request ended without a calibration (failure() says why)
  };

  /// Binds the detector (init()ed) and its sensor set, which outlive this object. A countdown_s
  /// that is not positive and finite requests at once.
  void init(TPoseDetector* detector, const SensorSet* set, double countdown_s);

  /// Starts a countdown at now_s. false (ignored) while a request is pending, or when the
  /// detector refuses it.
  bool request(double now_s);
  /// Feeds the frame to the detector when needed (see above) and reports what changed.
  Event on_frame(const TrackerFrame& frame);

  /// A calibration is in use.
  bool active() const { return number_ > 0; }
  /// The calibration in use (valid when active()).
  const Calibration& calibration() const { return calibration_; }
  /// 1 for the first calibration, 2 for the next, ...; 0 before the first.
  int number() const { return number_; }
  /// Frame time of the frame that completed the active calibration.
  double made_at_s() const { return made_at_s_; }
  /// A request is pending (counting down, or waiting for the hold after the countdown).
  bool pending() const { return pending_; }
  /// Seconds left of the countdown at now_s; 0 when none runs or it has ended.
  double countdown_left_s(double now_s) const;
  /// The best candidate window's failing check of the last failed request (rejection kNone
  /// when none failed since the last calibration).
  const TPoseCheck& failure() const { return failure_; }
  std::uint64_t requests() const { return requests_; }
  std::uint64_t failures() const { return failures_; }
  const TPoseDetector& detector() const { return *detector_; }
  const SensorSet& sensor_set() const { return *set_; }

 private:
  TPoseDetector* detector_ = nullptr;
  const SensorSet* set_ = nullptr;
  double countdown_s_ = 3.0;
  Calibration calibration_{};
  int number_ = 0;
  double made_at_s_ = 0.0;
  bool pending_ = false;
  double countdown_end_s_ = 0.0;
  TPoseCheck failure_{};
  std::uint64_t requests_ = 0, failures_ = 0;
};

/// The names of the takes of one run (docs/run.md, "Takes"): with record a folder (an existing
/// directory, or a path ending in '/'), DIR/take-001.bvh, take-002.bvh, ..., numbered on from
/// the highest take-NNN.bvh already there (an existing take is never replaced); else the first
/// take is record itself and take n >= 2 is record's stem + "-00n" + its extension
/// (take.bvh, take-002.bvh, ...), each replacing a file of that name. Allocates.
class TakeNames {
 public:
  /// Prepares the names; creates the folder when record ends in '/'. "" or why not.
  std::string init(const std::string& record);
  /// The path of take n (1, 2, ...).
  std::string path(int n) const;

 private:
  bool folder_ = false;
  std::filesystem::path base_;
  int first_ = 1;  ///< folder mode: the number of take 1
};

}  // namespace sparsecap::live
