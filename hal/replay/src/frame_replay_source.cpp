#include "sparsecap/hal/frame_replay_source.h"

#include <cmath>

namespace sparsecap::hal {

FrameReplaySource::FrameReplaySource(const FrameReplayConfig& config, std::span<const TrackerFrame> frames,
                                     Clock& clock)
    : config_(config), input_(frames), clock_(clock) {}

Result FrameReplaySource::_open(int* out_sensor_count) {
  if (input_.empty() || !(config_.speed > 0) || !std::isfinite(config_.speed)) return Result::invalid_argument;
  const int count = input_.front().sensor_count;
  if (count < 1 || count > kMaxSensors) return Result::invalid_argument;
  double previous = input_.front().time_s;
  for (const TrackerFrame& f : input_) {
    if (f.sensor_count != count || !std::isfinite(f.time_s) || f.time_s < previous) return Result::invalid_argument;
    previous = f.time_s;
  }
  frames_.assign(input_.begin(), input_.end());
  next_ = 0;
  sequence_ = 0;
  loop_offset_s_ = 0.0;
  *out_sensor_count = count;
  return Result::ok;
}

Result FrameReplaySource::_start() {
  start_s_ = clock_.now_s();
  set_state(SourceState::streaming);
  return Result::ok;
}

Result FrameReplaySource::_read_frame(double timeout_s, SourceFrame* out) {
  if (next_ == frames_.size()) {
    if (!config_.loop) {
      set_state(SourceState::finished);
      return Result::no_data;
    }
    // The next loop starts one mean frame interval after the last frame.
    const double span = frames_.back().time_s - frames_.front().time_s;
    const double step = frames_.size() > 1 ? span / static_cast<double>(frames_.size() - 1) : 1.0 / 60.0;
    loop_offset_s_ += span + step;
    next_ = 0;
  }
  const TrackerFrame& f = frames_[next_];
  const double t = f.time_s - frames_.front().time_s + loop_offset_s_;
  double time_s = t + frames_.front().time_s;
  if (config_.pacing == FramePacing::recorded) {
    const double due = start_s_ + t / config_.speed;
    const double deadline = clock_.now_s() + timeout_s;
    if (due > deadline) {
      clock_.sleep_until(deadline);
      return Result::timeout;
    }
    clock_.sleep_until(due);
    time_s = clock_.now_s();
  }
  out->frame = f;
  out->frame.time_s = time_s;
  out->has_device_time = false;
  out->device_time_s = 0.0;
  out->sequence = sequence_++;
  for (int s = 0; s < kMaxSensors; ++s) {
    const auto i = static_cast<std::size_t>(s);
    out->updated[i] = s < f.sensor_count && f.samples[i].tracked;
  }
  ++next_;
  ++mutable_stats().frames_completed;
  return Result::ok;
}

void FrameReplaySource::_close() {
  frames_.clear();
  frames_.shrink_to_fit();
}

}  // namespace sparsecap::hal
