// The frame loop's side of the console: a DaemonObserver that turns each turn of the loop into a
// ConsoleSnapshot (at most kPublishHz, and the turn a calibration or a take changes) and hands
// the server's requests to the loop. Nothing here allocates or blocks after construction.
//
// Per sensor, the noise estimate is the RMS over about half a second (exponential, tau 0.5 s) of
// the position's second difference p[t] - 2 p[t-1] + p[t-2] divided by sqrt(6): for white noise
// of standard deviation sigma on a still or smoothly moving tracker, sigma itself. Motion adds
// to it only through its acceleration (a^2 dt^2 per sample), small at the tracker's rate. The
// value at the frame a calibration was made is kept beside it.
#pragma once

#include <array>
#include <atomic>
#include <cstdint>

#include "sparsecap/console/console_snapshot.h"
#include "sparsecap/core/math.h"
#include "sparsecap/live/daemon_observer.h"

namespace sparsecap::console {

class ConsolePublisher final : public live::DaemonObserver {
 public:
  static constexpr double kPublishHz = 60.0;

  void on_loop(const live::DaemonView& view) noexcept override;
  live::DaemonRequests take_requests() noexcept override;

  /// Server side: asks the frame loop (any thread).
  void request_calibration() { calibrate_.store(true, std::memory_order_relaxed); }
  void request_start_take() { start_take_.store(true, std::memory_order_relaxed); }
  void request_stop_take() { stop_take_.store(true, std::memory_order_relaxed); }
  /// Server side: the newest snapshot (any thread).
  void read(ConsoleSnapshot* out) { buffer_.read(out); }

 private:
  struct SensorTrack {
    bool have_previous = false, have_two = false, was_tracked = false;
    std::array<float, 3> p1{}, p2{};  ///< the last two tracked positions (tracker frame)
    double mean_square = 0.0;         ///< EMA of |second difference|^2 / 6, m^2
    double last_tracked_s = -1.0;
    std::array<double, 64> times{};  ///< ring of recent tracked-sample times (rate)
    int next = 0, stored = 0;
    double noise_at_calibration_m = -1.0;
    std::uint64_t dropouts = 0;
  };
  void track_frame(const live::DaemonView& view);
  void fill(const live::DaemonView& view, ConsoleSnapshot* s);

  SnapshotBuffer buffer_;
  std::atomic<bool> calibrate_{false}, start_take_{false}, stop_take_{false};
  std::array<SensorTrack, kMaxSensors> sensors_{};
  std::array<Transform, kMaxJoints> world_{};
  int last_calibration_ = 0;
  bool last_recording_ = false;
  double last_publish_s_ = -1.0, rate_hz_ = 0.0, latency_ms_ = 0.0;
  double window_start_s_ = -1.0, window_latency_s_ = 0.0;  ///< rate and latency window
  std::uint64_t window_received_ = 0;
  std::uint64_t published_ = 0;
};

}  // namespace sparsecap::console
