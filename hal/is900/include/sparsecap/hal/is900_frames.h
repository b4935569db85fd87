// From IS-900 data records to frames (docs/hal.md, "Frames"), shared by the serial driver and
// the capture replay so both make the same frames from the same bytes.
//
// The box sends one record per active station per update, in station order. A frame closes
// when every mapped sensor has a record since the previous frame, or earlier when a sensor
// repeats before the others came (a station stopped reporting): the missing sensors then hold
// their last reading with tracked = false and updated = false (counted as frames_incomplete).
// The frame's time is the host receive time of the closing record, its device time that
// record's item 21 (ms after `MT`, us after `Mt`) in seconds.
#pragma once

#include <array>
#include <cstdint>

#include "sparsecap/hal/is900_protocol.h"
#include "sparsecap/hal/tracker_source.h"

namespace sparsecap::hal {

class Is900FrameAssembler {
 public:
  /// Sensors 0..sensor_count-1 (1..kMaxSensors) make a frame; forgets everything.
  void configure(int sensor_count, bool timestamp_us);
  /// Drops the frame being assembled (after a parser reset); held readings and the sequence stay.
  void reset();
  /// Takes one decoded record received at host_time_s. A frame it closes goes to queue;
  /// frames_completed, frames_incomplete and frames_superseded (queue overflow) are counted.
  void on_record(const Is900DataEvent& event, double host_time_s, FrameQueue& queue, SourceStats& stats);

 private:
  void close_frame(FrameQueue& queue, SourceStats& stats);

  SourceFrame pending_{};
  std::array<TrackerSample, kMaxSensors> held_{};
  std::uint32_t seen_ = 0;
  std::uint32_t expected_ = 0;
  int sensor_count_ = 0;
  double timestamp_scale_ = 1e-3;
  std::uint64_t sequence_ = 0;
};

/// Adds what a parser counted since the last update to SourceStats (resyncs, rejections, system
/// records), across parser resets.
class Is900ParserTally {
 public:
  void update(const Is900Parser& parser, SourceStats& stats);
  /// Call right after Is900Parser::reset().
  void on_parser_reset() { last_ = Is900Counters{}; }

 private:
  Is900Counters last_{};
};

}  // namespace sparsecap::hal
