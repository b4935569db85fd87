// The daemon's one-line live status (docs/run.md): tracker state and rate, latency, live
// sensors, calibration state (naming the sensors not tracked when that stops the T-pose), the
// frame counters and, while the take cannot be written, why (DISK FULL, FILE LIMIT), redrawn in place about twice a second on
// a terminal (carriage return, erase line), or printed as plain lines when asked for without
// one. Formatting uses a fixed buffer: nothing is allocated.
#pragma once

#include <array>
#include <cstdint>

#include "sparsecap/core/sensor_set.h"
#include "sparsecap/core/tpose_detector.h"
#include "sparsecap/hal/tracker_source.h"

namespace sparsecap::live {

struct RunCounters;

class StatusLine {
 public:
  /// enabled: draw at all; in_place: stderr is a terminal (redraw one line), else one line each.
  StatusLine(bool enabled, bool in_place) : enabled_(enabled), in_place_(in_place) {}
  /// The set whose sensors the line names (must outlive this object); none: no names.
  void set_sensor_set(const SensorSet* set) { set_ = set; }
  /// Notes one processed frame: its receive time, its latency, sensors live of the total, and
  /// which were tracked (bit i: sensor i of the set).
  void on_frame(double time_s, double latency_s, int live, int sensors, std::uint32_t tracked = ~0u);
  /// Draws when 0.5 s passed since the last draw.
  void maybe_draw(double now_s, hal::SourceState state, const TPoseDetector& detector, const RunCounters& counters);
  /// Erases the line in place (before other output); nothing when not drawn in place.
  void clear();

  static constexpr double kPeriodS = 0.5;

 private:
  bool enabled_, in_place_;
  bool drawn_ = false;
  double last_draw_s_ = -1.0;
  int frames_ = 0;
  double latency_sum_s_ = 0.0, latency_max_s_ = 0.0;
  int live_ = 0, sensors_ = 0;
  std::uint32_t tracked_ = ~0u;
  const SensorSet* set_ = nullptr;
  std::array<char, 320> text_{};
};

}  // namespace sparsecap::live
