// The one plausibility check of tracker readings, shared by the live daemon and offline replay
// (docs/conventions.md, "Impossible samples"): a reading no tracker can report (non-finite,
// beyond the tracker's range, a quaternion far from unit length) or no body can make (a jump
// from the sensor's last accepted reading faster than any limb moves) is treated as untracked
// for that step and counted; the pipeline then bridges it like any dropout. Fixed-size state,
// never allocates, never fails.
#pragma once

#include <array>
#include <cstdint>

#include "sparsecap/core/limits.h"
#include "sparsecap/core/tracker_sample.h"

namespace sparsecap {

struct SampleGateOptions {
  /// Largest |position| from the tracker's origin, metres (the IS-900's largest rooms are about
  /// 30 m across; nothing genuine lies farther).
  float max_range_m = 100.0f;
  /// Fastest a sensor may move between two accepted readings, metres per second (a hand at a
  /// throw peaks near 20 m/s)...
  float max_speed_m_s = 40.0f;
  /// ...plus this, whatever the time between them (timestamp jitter, a first step).
  float jump_slack_m = 0.5f;
  /// How far |q| may lie from 1.
  float max_quaternion_norm_error = 0.1f;
};

class SampleGate {
 public:
  explicit SampleGate(const SampleGateOptions& options = {}) : options_(options) {}

  /// Forgets the last accepted readings (a new session); the rejected count stays.
  void reset() { have_.fill(false); }

  /// Checks every tracked sample of frame (sensor_count of them, clamped to kMaxSensors). An
  /// impossible one becomes untracked and takes the sensor's last accepted reading (identity
  /// at the origin before any), so no later stage sees its values. Returns how many samples of
  /// this frame were rejected (also added to rejected()).
  int apply(TrackerFrame* frame);

  /// Samples rejected since construction.
  std::uint64_t rejected() const { return rejected_; }

 private:
  SampleGateOptions options_;
  std::array<TrackerSample, kMaxSensors> last_{};
  std::array<double, kMaxSensors> last_time_s_{};
  std::array<bool, kMaxSensors> have_{};
  std::uint64_t rejected_ = 0;
};

}  // namespace sparsecap
