#include "sparsecap/hal/tracker_source.h"

#include <chrono>
#include <cmath>
#include <thread>

#include "sparsecap/hal/is900_protocol.h"

namespace sparsecap::hal {

double SteadyClock::now_s() const {
  const auto t = std::chrono::steady_clock::now().time_since_epoch();
  return std::chrono::duration<double>(t).count();
}

void SteadyClock::sleep_until(double t) {
  const double dt = t - now_s();
  if (dt > 0) std::this_thread::sleep_for(std::chrono::duration<double>(dt));
}

Result StationMap::set(std::span<const char> stations) {
  if (stations.empty()) return Result::invalid_argument;
  if (stations.size() > static_cast<std::size_t>(kMaxSensors)) return Result::capacity_exceeded;
  std::array<char, kMaxSensors> ids{};
  for (std::size_t i = 0; i < stations.size(); ++i) {
    const int slot = is900_station_slot(static_cast<std::uint8_t>(stations[i]));
    if (slot < 0) return Result::invalid_argument;
    ids[i] = is900_station_id(slot);
    for (std::size_t j = 0; j < i; ++j) {
      if (ids[j] == ids[i]) return Result::invalid_argument;
    }
  }
  ids_ = ids;
  count_ = static_cast<int>(stations.size());
  return Result::ok;
}

int StationMap::sensor_of(char id) const {
  const int slot = is900_station_slot(static_cast<std::uint8_t>(id));
  if (slot < 0) return -1;
  const char canonical = is900_station_id(slot);
  for (int i = 0; i < count_; ++i) {
    if (ids_[static_cast<std::size_t>(i)] == canonical) return i;
  }
  return -1;
}

const char* describe(SourceState state) {
  switch (state) {
    case SourceState::closed: return "closed";
    case SourceState::idle: return "idle";
    case SourceState::disconnected: return "disconnected";
    case SourceState::configuring: return "configuring";
    case SourceState::streaming: return "streaming";
    case SourceState::finished: return "finished";
  }
  return "unknown";
}

Result TrackerSource::open() {
  if (state_ != SourceState::closed) return Result::invalid_argument;
  stats_ = SourceStats{};
  last_error_ = "";
  int count = 0;
  const Result r = _open(&count);
  if (failed(r)) {
    _close();
    return r;
  }
  if (count < 1 || count > kMaxSensors) {
    _close();
    return Result::invalid_argument;
  }
  sensor_count_ = count;
  state_ = SourceState::idle;
  return Result::ok;
}

Result TrackerSource::start() {
  if (state_ != SourceState::idle) return Result::invalid_argument;
  return _start();
}

Result TrackerSource::read_frame(double timeout_s, SourceFrame* out) {
  if (out == nullptr || !std::isfinite(timeout_s) || timeout_s < 0) return Result::invalid_argument;
  if (state_ == SourceState::closed || state_ == SourceState::idle) return Result::invalid_argument;
  if (state_ == SourceState::finished) return Result::no_data;
  const Result r = _read_frame(timeout_s, out);
  if (r == Result::ok) {
    out->frame.sensor_count = sensor_count_;
    ++stats_.frames_delivered;
  } else if (r == Result::timeout) {
    ++stats_.read_timeouts;
  }
  return r;
}

void TrackerSource::close() {
  if (state_ != SourceState::closed) _close();
  state_ = SourceState::closed;
}

bool FrameQueue::push(const SourceFrame& frame) {
  bool dropped = false;
  if (count_ == kCapacity) {
    head_ = (head_ + 1) % kCapacity;
    --count_;
    dropped = true;
  }
  frames_[static_cast<std::size_t>((head_ + count_) % kCapacity)] = frame;
  ++count_;
  return dropped;
}

bool FrameQueue::pop_oldest(SourceFrame* out) {
  if (count_ == 0) return false;
  *out = frames_[static_cast<std::size_t>(head_)];
  head_ = (head_ + 1) % kCapacity;
  --count_;
  return true;
}

int FrameQueue::take_newest(SourceFrame* out) {
  if (count_ == 0) return -1;
  *out = frames_[static_cast<std::size_t>((head_ + count_ - 1) % kCapacity)];
  const int dropped = count_ - 1;
  clear();
  return dropped;
}

}  // namespace sparsecap::hal
