// Replay of already-parsed tracker frames (docs/hal.md, "Backends"). hal does not read CSV
// recordings: platform/replay's reader (sparsecap::replay::read_recording_file +
// to_tracker_frames) parses them, and the caller hands the frames over; open() copies them (the one
// allocation), so the caller's vector may go away afterwards.
#pragma once

#include <span>
#include <vector>

#include "sparsecap/hal/tracker_source.h"

namespace sparsecap::hal {

/// How a frame replay is timed.
enum class FramePacing : std::uint8_t {
  as_fast_as_possible,  ///< every read_frame returns the next frame at once
  recorded,             ///< frame k is released at start + (t_k - t_0) / speed on the clock
};

struct FrameReplayConfig {
  FramePacing pacing = FramePacing::as_fast_as_possible;
  double speed = 1.0;  ///< > 0
  bool loop = false;   ///< start again after the last frame (times keep increasing)
};

/// Plays frames in order. Frame time_s: recorded pacing, the clock time the frame was released;
/// as fast as possible, the frame's own time (plus whole loop durations when looping). updated
/// is set for every tracked sensor; there is no device time.
class FrameReplaySource final : public TrackerSource {
 public:
  /// frames is read at open(): every frame must have the same sensor_count (1..kMaxSensors) and
  /// non-decreasing finite times, else open() fails with invalid_argument.
  FrameReplaySource(const FrameReplayConfig& config, std::span<const TrackerFrame> frames, Clock& clock);

 protected:
  Result _open(int* out_sensor_count) override;
  Result _start() override;
  Result _read_frame(double timeout_s, SourceFrame* out) override;
  void _close() override;

 private:
  FrameReplayConfig config_;
  std::span<const TrackerFrame> input_;
  Clock& clock_;
  std::vector<TrackerFrame> frames_;
  std::size_t next_ = 0;
  std::uint64_t sequence_ = 0;
  double start_s_ = 0.0;
  double loop_offset_s_ = 0.0;
};

}  // namespace sparsecap::hal
