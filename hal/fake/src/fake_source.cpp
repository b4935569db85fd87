#include "sparsecap/hal/fake_source.h"

#include <cmath>

namespace sparsecap::hal {

FakeTrackerSource::FakeTrackerSource(const FakeSourceConfig& config, Clock& clock) : config_(config), clock_(clock) {}

Result FakeTrackerSource::_open(int* out_sensor_count) {
  if (config_.sensor_count < 1 || config_.sensor_count > kMaxSensors || !(config_.rate_hz > 0) ||
      !std::isfinite(config_.rate_hz) || config_.untracked_every < 0 || config_.untracked_sensor < 0 ||
      config_.untracked_sensor >= config_.sensor_count) {
    return Result::invalid_argument;
  }
  k_ = 0;
  *out_sensor_count = config_.sensor_count;
  return Result::ok;
}

Result FakeTrackerSource::_start() {
  start_s_ = clock_.now_s();
  set_state(SourceState::streaming);
  return Result::ok;
}

TrackerSample FakeTrackerSource::sample(int sensor, std::uint64_t k) const {
  TrackerSample s = config_.fixed_samples[static_cast<std::size_t>(sensor)];
  s.orientation.normalize();
  if (config_.motion == FakeSourceConfig::Motion::synthetic) {
    constexpr double kTwoPi = 6.283185307179586;
    const double t = static_cast<double>(k) / config_.rate_hz;
    const double phase = kTwoPi * (0.5 * t) + 0.7 * sensor;
    s.position += Vec3(static_cast<float>(0.05 * std::cos(phase)), static_cast<float>(0.05 * std::sin(phase)), 0.0f);
    const float yaw = static_cast<float>(10.0 * std::sin(phase) * kTwoPi / 360.0);
    s.orientation = (Quat(Eigen::AngleAxisf(yaw, Vec3::UnitZ())) * s.orientation).normalized();
  }
  s.tracked = !(config_.untracked_every > 0 && sensor == config_.untracked_sensor &&
                k % static_cast<std::uint64_t>(config_.untracked_every) == 0);
  return s;
}

Result FakeTrackerSource::_read_frame(double timeout_s, SourceFrame* out) {
  const double offset = static_cast<double>(k_) / config_.rate_hz;
  const double due = start_s_ + offset;
  if (config_.paced) {
    const double deadline = clock_.now_s() + timeout_s;
    if (due > deadline) {
      clock_.sleep_until(deadline);
      return Result::timeout;
    }
    clock_.sleep_until(due);
  }
  out->frame.time_s = due;
  out->frame.sensor_count = config_.sensor_count;
  for (int s = 0; s < kMaxSensors; ++s) {
    const auto i = static_cast<std::size_t>(s);
    out->updated[i] = s < config_.sensor_count;
    out->frame.samples[i] = s < config_.sensor_count ? sample(s, k_) : TrackerSample{};
  }
  out->device_time_s = offset;
  out->has_device_time = true;
  out->sequence = k_++;
  ++mutable_stats().frames_completed;
  return Result::ok;
}

}  // namespace sparsecap::hal
