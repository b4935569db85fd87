// The capture daemon's window for an observer in the same process (the operator's console,
// platform/console, docs/run.md "Console"): once per turn of the frame loop the daemon shows it
// what it holds (DaemonView, references valid for the call only) and takes the observer's
// requests (calibrate, start or stop a take). Both calls run on the frame loop's thread: an
// observer must neither block nor allocate in them.
#pragma once

#include <cstdint>

#include "sparsecap/core/pose.h"
#include "sparsecap/core/skeleton.h"
#include "sparsecap/hal/tracker_source.h"
#include "sparsecap/live/live_calibration.h"

namespace sparsecap::live {

struct RunCounters;

/// The take being written, as the frame loop knows it.
struct TakeView {
  bool enabled = false;    ///< --record was given (takes can be started)
  bool recording = false;  ///< a take is open and frames go into it
  const char* path = "";   ///< the open take's path ("" when none)
  std::uint64_t frames = 0;
  double started_s = 0.0;  ///< frame time of its first frame (0 before one)
};

/// One turn of the frame loop. frame and pose are null when the turn brought no frame, or no
/// reconstructed pose (before calibration).
struct DaemonView {
  double now_s = 0.0;    ///< the tracker frames' time base (monotonic)
  double start_s = 0.0;  ///< now_s at start
  const hal::SourceFrame* frame = nullptr;
  const Pose* pose = nullptr;  ///< room pose: FK with `skeleton` gives the room's metres
  const Skeleton* skeleton = nullptr;
  const LiveCalibration* calibration = nullptr;
  const RunCounters* counters = nullptr;
  const hal::SourceStats* source_stats = nullptr;
  hal::SourceState source_state = hal::SourceState::disconnected;
  TakeView take;
  const char* vmc_target = "";  ///< "" when VMC is off
};

/// What an observer asks of the frame loop (each true once per request).
struct DaemonRequests {
  bool calibrate = false;
  bool start_take = false;
  bool stop_take = false;
};

class DaemonObserver {
 public:
  virtual ~DaemonObserver() = default;
  /// Sees one turn of the loop. Frame loop thread; must not block or allocate.
  virtual void on_loop(const DaemonView& view) noexcept = 0;
  /// The requests made since the last call, cleared. Frame loop thread; must not block or allocate.
  virtual DaemonRequests take_requests() noexcept = 0;
};

}  // namespace sparsecap::live
