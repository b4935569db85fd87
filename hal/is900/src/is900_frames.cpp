#include "sparsecap/hal/is900_frames.h"

namespace sparsecap::hal {

void Is900FrameAssembler::configure(int sensor_count, bool timestamp_us) {
  sensor_count_ = sensor_count;
  expected_ = sensor_count >= 32 ? 0xFFFFFFFFu : ((1u << sensor_count) - 1u);
  timestamp_scale_ = timestamp_us ? 1e-6 : 1e-3;
  held_ = {};
  sequence_ = 0;
  reset();
}

void Is900FrameAssembler::reset() {
  pending_ = SourceFrame{};
  seen_ = 0;
}

void Is900FrameAssembler::on_record(const Is900DataEvent& event, double host_time_s, FrameQueue& queue,
                                    SourceStats& stats) {
  const int s = event.sensor_index;
  if (s < 0 || s >= sensor_count_) return;
  const std::uint32_t bit = 1u << s;
  if ((seen_ & bit) != 0) close_frame(queue, stats);
  const auto i = static_cast<std::size_t>(s);
  pending_.frame.samples[i] = event.sample;
  pending_.updated[i] = true;
  pending_.frame.time_s = host_time_s;
  pending_.has_device_time = event.has_timestamp;
  pending_.device_time_s = event.has_timestamp ? static_cast<double>(event.timestamp) * timestamp_scale_ : 0.0;
  seen_ |= bit;
  ++stats.records;
  stats.last_record_time_s = host_time_s;
  if (seen_ == expected_) close_frame(queue, stats);
}

void Is900FrameAssembler::close_frame(FrameQueue& queue, SourceStats& stats) {
  for (int s = 0; s < sensor_count_; ++s) {
    const auto i = static_cast<std::size_t>(s);
    if ((seen_ & (1u << s)) != 0) {
      held_[i] = pending_.frame.samples[i];
    } else {
      pending_.frame.samples[i] = held_[i];
      pending_.frame.samples[i].tracked = false;
      pending_.updated[i] = false;
    }
  }
  pending_.frame.sensor_count = sensor_count_;
  pending_.sequence = sequence_++;
  ++stats.frames_completed;
  if (seen_ != expected_) ++stats.frames_incomplete;
  if (queue.push(pending_)) ++stats.frames_superseded;
  reset();
}

void Is900ParserTally::update(const Is900Parser& parser, SourceStats& stats) {
  const Is900Counters& c = parser.counters();
  stats.resyncs += c.resyncs - last_.resyncs;
  stats.rejected += c.rejected_total() - last_.rejected_total();
  stats.system_records += c.status_records - last_.status_records;
  last_ = c;
}

}  // namespace sparsecap::hal
