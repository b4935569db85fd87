// The daemon's one-line live status (docs/run.md): tracker state and rate, latency, live
// sensors, calibration state (the active calibration's number and time, a countdown, the failing
// check of a hold or of a failed request), the frame counters and, while the take cannot be
// written, why (DISK FULL, FILE LIMIT), redrawn in place about twice a second on
// a terminal (carriage return, erase line), or printed as plain lines when asked for without
// one. Formatting uses a fixed buffer: nothing is allocated.
#pragma once

#include <array>
#include <cstdint>
#include <span>

#include "sparsecap/core/sensor_set.h"
#include "sparsecap/core/tpose_detector.h"
#include "sparsecap/hal/tracker_source.h"
#include "sparsecap/live/live_calibration.h"

namespace sparsecap::live {

struct RunCounters;

class StatusLine {
 public:
  /// enabled: draw at all; in_place: stderr is a terminal (redraw one line), else one line each.
  StatusLine(bool enabled, bool in_place);
  /// The set whose sensors the line names (must outlive this object); none: no names.
  void set_sensor_set(const SensorSet* set) { set_ = set; }
  /// Notes one processed frame: its receive time, its latency, sensors live of the total, and
  /// which were tracked (bit i: sensor i of the set).
  void on_frame(double time_s, double latency_s, int live, int sensors, std::uint32_t tracked = ~0u);
  /// Draws when 0.5 s passed since the last draw.
  /// now_s is in the tracker frames' time base (the countdown's).
  void maybe_draw(double now_s, hal::SourceState state, const LiveCalibration& calibration,
                  const RunCounters& counters);
  /// Formats the calibration part of the line into out (NUL-terminated, truncated to fit).
  static void format_calibration(double now_s, const LiveCalibration& calibration, const char* made_at,
                                 std::span<char> out);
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
  int shown_number_ = 0;            ///< calibration whose wall-clock time made_at_ holds
  std::array<char, 16> made_at_{};  ///< "HH:MM:SS", local time
  std::array<char, 192> calibration_{};
  std::array<char, 320> text_{};
};

}  // namespace sparsecap::live
