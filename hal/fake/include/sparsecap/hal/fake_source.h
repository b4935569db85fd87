// A do-nothing-but-plausible tracker (docs/hal.md, "Backends"): deterministic synthetic motion
// or fixed samples at a fixed rate, for tests, demos and builds without hardware.
#pragma once

#include <array>
#include <cstdint>

#include "sparsecap/hal/tracker_source.h"

namespace sparsecap::hal {

struct FakeSourceConfig {
  enum class Motion : std::uint8_t {
    fixed,      ///< every frame carries fixed_samples
    synthetic,  ///< fixed_samples plus a slow deterministic sway: position moves on a small
                ///< circle (radius 5 cm, 0.5 Hz, phase per sensor), orientation turns about Z (+-10 deg)
  };
  int sensor_count = 6;    ///< 1..kMaxSensors
  double rate_hz = 120.0;  ///< > 0
  Motion motion = Motion::synthetic;
  /// Base readings per sensor (tracked flags are ignored: see untracked_*).
  std::array<TrackerSample, kMaxSensors> fixed_samples{};
  /// When > 0: sensor untracked_sensor is untracked in every frame k with k % untracked_every == 0.
  int untracked_every = 0;
  int untracked_sensor = 0;
  /// true: frames wait for their time on the clock (k / rate after start); false: every
  /// read_frame returns the next frame at once with time start + k / rate.
  bool paced = true;
};

/// Frame k has time start + k / rate_hz, device time k / rate_hz, every sensor updated.
class FakeTrackerSource final : public TrackerSource {
 public:
  FakeTrackerSource(const FakeSourceConfig& config, Clock& clock);

  /// The sample of sensor s in frame k (what read_frame delivers), for tests.
  TrackerSample sample(int sensor, std::uint64_t k) const;

 protected:
  Result _open(int* out_sensor_count) override;
  Result _start() override;
  Result _read_frame(double timeout_s, SourceFrame* out) override;
  void _close() override {}

 private:
  FakeSourceConfig config_;
  Clock& clock_;
  std::uint64_t k_ = 0;
  double start_s_ = 0.0;
};

}  // namespace sparsecap::hal
