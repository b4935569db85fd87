// `sparsecap run`, the on-board capture daemon (docs/run.md): trackers on a serial link
// (hal Is900SerialSource) -> hands-free T-pose calibration (TPoseDetector) -> a full-body pose
// per frame set (Reconstructor) -> VMC over UDP and a crash-safe BVH take. Everything is sized
// before the first frame; the frame loop allocates nothing.
#pragma once

#include <cstdint>

#include "sparsecap/live/daemon_observer.h"
#include "sparsecap/live/run_config.h"

namespace sparsecap::live {

/// Where every frame went. received = before_calibration + reconstructed + reconstruct_failures;
/// with VMC on, streamed + stream_errors = received (status-only bundles before calibration);
/// with recording on, recorded + record_errors = reconstructed (a take that could not be
/// opened, a full disk, the file size limit: every frame not written is a record error).
struct RunCounters {
  std::uint64_t received = 0;            ///< frames the tracker source delivered
  std::uint64_t superseded = 0;          ///< frames the source completed but never delivered
  std::uint64_t before_calibration = 0;  ///< fed to the T-pose detector only
  std::uint64_t reconstructed = 0;
  std::uint64_t reconstruct_failures = 0;
  std::uint64_t streamed = 0;        ///< VMC bundles sent
  std::uint64_t streamed_poses = 0;  ///< of which carried a pose
  std::uint64_t stream_errors = 0;
  std::uint64_t recorded = 0;  ///< BVH frame lines written
  std::uint64_t record_errors = 0;
  std::uint64_t rejected = 0;    ///< records the IS-900 parser refused (all reasons)
  std::uint64_t incomplete = 0;  ///< frames completed with at least one sensor missing
  std::uint64_t implausible_samples =
      0;  ///< tracked samples no tracker or body can give (SampleGate), untracked instead
  /// The take is not growing (the last frame write failed: a full disk, the file size limit):
  /// the status line says so; a VMC sender may read it for its OK state. record_errno: why.
  bool record_failing = false;
  int record_errno = 0;
  double latency_sum_s = 0.0, latency_max_s = 0.0;  ///< receive -> sent and recorded
  double first_frame_s = 0.0, last_frame_s = 0.0;   ///< receive times (rate = received frames over them)
  std::uint64_t reconnects = 0, watchdog_resets = 0, bringups = 0;
  /// Calibrations made (the first one included), requests (countdowns started), requests that
  /// ended without a calibration, takes opened.
  std::uint64_t calibrations = 0, calibration_requests = 0, calibration_failures = 0, takes = 0;
  /// Control port: datagrams received, calibration requests (Exec) among them, datagrams that
  /// were not OSC (dropped).
  std::uint64_t control_datagrams = 0, control_requests = 0, control_garbage = 0;
};

/// Asks a running daemon to finish (async-signal-safe: the SIGINT/SIGTERM handler calls it).
void request_stop();

/// Asks a running daemon to calibrate on demand (a countdown, docs/run.md; async-signal-safe:
/// the SIGUSR1 handler calls it).
void request_calibration();

/// Runs the daemon until stopped (signal, config.seconds) and prints the summary. Returns the
/// process exit status: 0 after a clean stop, 1 when start-up failed (message on stderr).
/// observer (the console; may be null) sees every turn of the frame loop and may ask for a
/// calibration or for a take to stop or start (daemon_observer.h).
int run_capture_daemon(const RunConfig& config, DaemonObserver* observer = nullptr);

}  // namespace sparsecap::live
