// What the operator's console shows (docs/run.md, "Console"), as one fixed-size, trivially
// copyable record, and the triple buffer that hands it from the frame loop to the server
// threads. The frame loop fills the back copy and publishes it with one atomic exchange: it never
// waits for a reader and never allocates. Readers (any number of server threads) take the newest
// published copy under a mutex of their own, which the writer never touches.
#pragma once

#include <array>
#include <atomic>
#include <cstdint>
#include <mutex>
#include <type_traits>

#include "sparsecap/core/limits.h"
#include "sparsecap/core/sensor_set.h"

namespace sparsecap::console {

/// One tracker as the console shows it.
struct SensorSnapshot {
  std::array<char, kMaxSensorNameLength + 1> name{};
  bool tracked = false;
  float rate_hz = 0.0f;                   ///< tracked samples per second over the last second
  float age_s = -1.0f;                    ///< since its last tracked sample; < 0 before one
  float noise_mm = 0.0f;                  ///< position noise now (see ConsolePublisher)
  float noise_at_calibration_mm = -1.0f;  ///< the same estimate when the active calibration was made; < 0 before one
  std::uint64_t dropouts = 0;             ///< tracked -> untracked transitions
  std::array<float, 3> position{};        ///< where it measures, room metres (model axes: Y up)
};

struct ConsoleSnapshot {
  std::uint64_t sequence = 0;  ///< publications so far (0: nothing published yet)
  double time_s = 0.0;         ///< seconds since the daemon started
  std::array<char, 24> source_state{};
  float rate_hz = 0.0f, latency_ms = 0.0f;
  // The link.
  std::uint64_t bringups = 0, reconnects = 0, watchdog_resets = 0, link_losses = 0;
  std::uint64_t bytes_received = 0, parse_errors = 0, resyncs = 0;
  std::uint64_t received = 0, reconstructed = 0, incomplete = 0, implausible = 0;
  // Calibration.
  std::array<char, 16> calibration_state{};  ///< waiting, holding, countdown, requested, calibrated
  std::array<char, 192> calibration_text{};  ///< the status line's calibration part
  std::array<char, 160> refusal{};           ///< why a hold is refused now ("" when none is)
  float hold_progress = 0.0f;                ///< 0..1 of the hold
  float countdown_left_s = 0.0f;
  int calibration_number = 0;  ///< 0 before the first
  std::uint64_t calibration_requests = 0, calibration_failures = 0;
  float scale = 0.0f, rms_offset_cm = 0.0f, max_offset_cm = 0.0f, rms_offset_deg = 0.0f, offset_cost = 0.0f;
  float position_spread_mm = 0.0f, scale_spread = 0.0f, pivot_residual_mm = 0.0f;
  int arm_pivots = 0;  ///< arms-down hold used: shoulder pivots measured
  std::array<char, 96> arms_down_note{};
  // The pose (room metres, model axes) and the trackers.
  bool pose_valid = false;
  int joint_count = 0;
  std::array<std::array<float, 3>, kMaxJoints> joints{};
  std::array<std::int16_t, kMaxJoints> parents{};
  int sensor_count = 0;
  std::array<SensorSnapshot, kMaxSensors> sensors{};
  // Takes.
  bool record_enabled = false, recording = false, record_failing = false;
  int record_errno = 0;
  std::array<char, 128> take_name{};  ///< file name of the open take ("" when none)
  std::uint64_t take_frames = 0, takes = 0, recorded = 0, record_errors = 0;
  double take_duration_s = 0.0;
  // VMC.
  std::array<char, 96> vmc_target{};
  std::uint64_t streamed = 0, streamed_poses = 0, stream_errors = 0;
};
static_assert(std::is_trivially_copyable_v<ConsoleSnapshot>);

/// One writer (the frame loop), any number of readers. Triple buffer: the writer owns one copy,
/// one sits published, the readers' side owns the third.
class SnapshotBuffer {
 public:
  /// The writer's copy, to fill before publish(). Writer thread only.
  ConsoleSnapshot& back() { return copies_[back_]; }
  /// Makes back() the newest published copy and hands the writer another. Never blocks or
  /// allocates.
  void publish() {
    const unsigned published = middle_.exchange(back_ | kFresh, std::memory_order_acq_rel);
    back_ = published & kIndex;
  }
  /// Copies the newest published snapshot into out (sequence 0 before the first). Readers
  /// only; never waits for the writer.
  void read(ConsoleSnapshot* out) {
    std::lock_guard<std::mutex> lock(read_mutex_);
    if (middle_.load(std::memory_order_acquire) & kFresh) {
      front_ = middle_.exchange(front_, std::memory_order_acq_rel) & kIndex;
    }
    *out = copies_[front_];
  }

 private:
  static constexpr unsigned kFresh = 4u, kIndex = 3u;
  std::array<ConsoleSnapshot, 3> copies_{};
  unsigned back_ = 0;                ///< writer's
  std::atomic<unsigned> middle_{1};  ///< published (| kFresh when not yet read)
  unsigned front_ = 2;               ///< readers', under read_mutex_
  std::mutex read_mutex_;
};

}  // namespace sparsecap::console
