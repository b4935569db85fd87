#include "sparsecap/hal/is900_source.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>

#include "sparsecap/hal/is900_capture.h"

namespace sparsecap::hal {

namespace {

bool positive(double v) { return std::isfinite(v) && v > 0; }

/// Writes `O{n},c1,c2,...\r` (query: `O{n}\r`) into out; returns false when it does not fit.
bool format_list_command(char station, const Is900OutputList* list, std::span<char> out) {
  int n = std::snprintf(out.data(), out.size(), "O%c", station);
  if (n < 0 || static_cast<std::size_t>(n) >= out.size()) return false;
  if (list != nullptr) {
    for (const std::uint8_t code : list->codes()) {
      const int m = std::snprintf(out.data() + n, out.size() - static_cast<std::size_t>(n), ",%d", code);
      if (m < 0 || static_cast<std::size_t>(n + m) >= out.size()) return false;
      n += m;
    }
  }
  if (static_cast<std::size_t>(n + 1) >= out.size()) return false;
  out[static_cast<std::size_t>(n)] = '\r';
  out[static_cast<std::size_t>(n + 1)] = 0;
  return true;
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Configuration
// ---------------------------------------------------------------------------------------------

Result Is900LinkConfig::parser_config(Is900Config* out) const {
  if (stations.sensor_count() < 1) return Result::invalid_argument;
  Is900Config c;
  c.format.mode = Is900Mode::binary;
  c.format.units = units;
  for (int s = 0; s < stations.sensor_count(); ++s) {
    if (const Result r = c.add_station(stations.station(s), output_list, s); failed(r)) return r;
  }
  if (const Result r = c.validate(); failed(r)) return r;
  *out = c;
  return Result::ok;
}

Result Is900SerialSourceConfig::validate() const {
  if (failed(serial.validate())) return Result::invalid_argument;
  Is900Config pc;
  if (failed(link.parser_config(&pc))) return Result::invalid_argument;
  if (!positive(stop_settle_s) || !positive(reply_timeout_s) || !positive(list_reply_timeout_s) ||
      !positive(watchdog_s) || !positive(backoff_initial_s) || !positive(backoff_max_s) ||
      backoff_max_s < backoff_initial_s || status_attempts < 1 || units_attempts < 1) {
    return Result::invalid_argument;
  }
  return Result::ok;
}

// ---------------------------------------------------------------------------------------------
// Source
// ---------------------------------------------------------------------------------------------

Is900SerialSource::Is900SerialSource(const Is900SerialSourceConfig& config, SerialTransport& transport, Clock& clock)
    : config_(config), transport_(transport), clock_(clock) {}

Is900SerialSource::~Is900SerialSource() { close(); }

Result Is900SerialSource::_open(int* out_sensor_count) {
  if (const Result r = config_.validate(); failed(r)) return r;
  if (const Result r = config_.link.parser_config(&parser_config_); failed(r)) return r;
  parser_.reset();
  if (const Result r = parser_.configure(parser_config_); failed(r)) return r;
  tally_.on_parser_reset();
  assembler_.configure(config_.link.stations.sensor_count(), config_.link.timestamp_us);
  queue_.clear();
  step_ = Step::idle;
  backoff_s_ = config_.backoff_initial_s;
  link_lost_ = false;
  capturing_ = config_.capture != nullptr && config_.capture->is_open();
  *out_sensor_count = config_.link.stations.sensor_count();
  return Result::ok;
}

Result Is900SerialSource::_start() {
  step_ = Step::wait_reconnect;
  retry_at_ = clock_.now_s();  // first attempt at once
  set_state(SourceState::disconnected);
  return Result::ok;
}

void Is900SerialSource::_close() {
  transport_.close();
  step_ = Step::idle;
  queue_.clear();
}

void Is900SerialSource::capture(std::uint8_t kind, double t, std::span<const std::uint8_t> bytes) {
  if (!capturing_) return;
  if (failed(config_.capture->write(static_cast<RawCaptureKind>(kind), t, bytes))) {
    capturing_ = false;
    ++mutable_stats().capture_errors;
  }
}

bool Is900SerialSource::send(const char* text) {
  if (send_failed_) return false;
  const auto bytes = std::span<const std::uint8_t>(reinterpret_cast<const std::uint8_t*>(text), std::strlen(text));
  capture(static_cast<std::uint8_t>(RawCaptureKind::sent), clock_.now_s(), bytes);
  if (failed(transport_.write(bytes))) {
    send_failed_ = true;
    return false;
  }
  mutable_stats().bytes_sent += bytes.size();
  return true;
}

void Is900SerialSource::reset_parser(double now) {
  parser_.reset();
  tally_.on_parser_reset();
  assembler_.reset();
  status_pending_ = false;
  list_pending_ = false;
  capture(static_cast<std::uint8_t>(RawCaptureKind::parser_reset), now, {});
}

void Is900SerialSource::lose_link(double now, const char* why) {
  transport_.close();
  set_last_error(why);
  reset_parser(now);
  queue_.clear();
  step_ = Step::wait_reconnect;
  retry_at_ = now + backoff_s_;
  backoff_s_ = std::min(backoff_s_ * 2.0, config_.backoff_max_s);
  link_lost_ = true;
  set_state(SourceState::disconnected);
}

void Is900SerialSource::abandon_bringup(double now, const char* why) {
  ++mutable_stats().bringup_failures;
  lose_link(now, why);
}

void Is900SerialSource::try_connect(double now) {
  SourceStats& stats = mutable_stats();
  ++stats.open_attempts;
  if (failed(transport_.open(config_.serial))) {
    ++stats.open_failures;
    set_last_error("cannot open the serial device");
    retry_at_ = now + backoff_s_;
    backoff_s_ = std::min(backoff_s_ * 2.0, config_.backoff_max_s);
    return;
  }
  begin_bringup(now);
}

void Is900SerialSource::begin_bringup(double now) {
  ++mutable_stats().bringups;
  set_state(SourceState::configuring);
  send_failed_ = false;
  queue_.clear();
  assembler_.reset();
  (void)send("c");
  step_ = Step::stop_settle;
  step_deadline_ = now + config_.stop_settle_s;
}

void Is900SerialSource::send_station_list(double now) {
  std::array<char, 96> command{};
  const char id = config_.link.stations.station(station_);
  (void)format_list_command(id, &config_.link.output_list, command);
  (void)send(command.data());
  if (!config_.verify_output_lists) {
    next_station(now);
    return;
  }
  (void)format_list_command(id, nullptr, command);
  (void)send(command.data());
  list_pending_ = false;
  step_ = Step::list_wait;
  step_deadline_ = now + config_.list_reply_timeout_s;
}

void Is900SerialSource::next_station(double now) {
  ++station_;
  list_retried_ = false;
  if (station_ < config_.link.stations.sensor_count()) {
    send_station_list(now);
    return;
  }
  (void)send("f");
  (void)send(config_.link.timestamp_us ? "Mt\r" : "MT\r");
  (void)send("MZ\r");
  (void)send("C");
  enter_streaming(now);
}

void Is900SerialSource::enter_streaming(double now) {
  step_ = Step::streaming;
  step_deadline_ = now + config_.watchdog_s;
  backoff_s_ = config_.backoff_initial_s;
  if (link_lost_) {
    ++mutable_stats().reconnects;
    link_lost_ = false;
  }
  set_last_error("");
  set_state(SourceState::streaming);
}

void Is900SerialSource::on_step_deadline(double now) {
  switch (step_) {
    case Step::stop_settle:
      if (failed(transport_.flush_input())) {
        lose_link(now, "flushing the serial input failed");
        return;
      }
      reset_parser(now);
      (void)send("S");
      attempts_ = 1;
      step_ = Step::status_wait;
      step_deadline_ = now + config_.reply_timeout_s;
      return;
    case Step::status_wait:
    case Step::units_wait: {
      const bool units = step_ == Step::units_wait;
      if (attempts_ >= (units ? config_.units_attempts : config_.status_attempts)) {
        abandon_bringup(now, "no status reply from the tracker");
        return;
      }
      ++attempts_;
      if (units) (void)send(config_.link.units == Is900Units::centimetres ? "u" : "U");
      (void)send("S");
      step_deadline_ = now + config_.reply_timeout_s;
      return;
    }
    case Step::list_wait:
      ++mutable_stats().output_lists_unverified;  // tolerated: some firmware does not answer
      next_station(now);
      return;
    case Step::streaming:
      ++mutable_stats().watchdog_resets;
      set_last_error("watchdog: no record in time, reconfiguring");
      reset_parser(now);
      begin_bringup(now);
      return;
    case Step::idle:
    case Step::wait_reconnect: return;
  }
}

void Is900SerialSource::after_feed(double now) {
  SourceStats& stats = mutable_stats();
  if (status_pending_) {
    status_pending_ = false;
    if (step_ == Step::status_wait) {
      // The tracker answers: set the units and ask again to confirm them.
      (void)send(config_.link.units == Is900Units::centimetres ? "u" : "U");
      (void)send("S");
      attempts_ = 1;
      step_ = Step::units_wait;
      step_deadline_ = now + config_.reply_timeout_s;
    } else if (step_ == Step::units_wait) {
      const bool want_cm = config_.link.units == Is900Units::centimetres;
      if (status_.centimetres == want_cm) {
        station_ = 0;
        list_retried_ = false;
        send_station_list(now);
      } else {
        ++stats.units_mismatches;
        if (attempts_ >= config_.units_attempts) {
          abandon_bringup(now, "the tracker does not confirm the units set");
          return;
        }
        ++attempts_;
        (void)send(want_cm ? "u" : "U");
        (void)send("S");
        step_deadline_ = now + config_.reply_timeout_s;
      }
    }
  }
  if (list_pending_ && step_ == Step::list_wait) {
    list_pending_ = false;
    const char id = config_.link.stations.station(station_);
    if (list_reply_.station == id) {
      const auto codes = config_.link.output_list.codes();
      bool same = list_reply_.code_count == static_cast<int>(codes.size());
      for (std::size_t i = 0; same && i < codes.size(); ++i) same = list_reply_.codes[i] == codes[i];
      if (same) {
        next_station(now);
      } else {
        ++stats.output_list_mismatches;
        if (list_retried_) {
          abandon_bringup(now, "the tracker does not take the output list");
          return;
        }
        list_retried_ = true;
        send_station_list(now);
      }
    }
  }
}

Result Is900SerialSource::_read_frame(double timeout_s, SourceFrame* out) {
  const double deadline = clock_.now_s() + timeout_s;
  SourceStats& stats = mutable_stats();
  bool first = true;
  while (true) {
    if (step_ == Step::streaming && queue_.size() > 0) {
      const int dropped = queue_.take_newest(out);
      stats.frames_superseded += static_cast<std::uint64_t>(dropped);
      return Result::ok;
    }
    double now = clock_.now_s();
    if (send_failed_ && step_ != Step::wait_reconnect) {
      ++stats.link_losses;
      lose_link(now, "writing to the serial device failed");
      continue;
    }
    if (step_ == Step::wait_reconnect) {
      if (now >= retry_at_) {
        try_connect(now);
        continue;
      }
      if (now >= deadline) return Result::timeout;
      clock_.sleep_until(std::min(retry_at_, deadline));
      continue;
    }
    if (now >= step_deadline_) {
      on_step_deadline(now);
      after_feed(now);
      continue;
    }
    if (now >= deadline && !first) return Result::timeout;
    first = false;
    const double wait = std::max(0.0, std::min(step_deadline_, deadline) - now);
    int n = 0;
    const Result r = transport_.read(rx_, wait, &n);
    if (failed(r)) {
      ++stats.link_losses;
      lose_link(clock_.now_s(), "reading from the serial device failed");
      continue;
    }
    if (n <= 0) continue;
    now = clock_.now_s();
    const auto bytes = std::span<const std::uint8_t>(rx_.data(), static_cast<std::size_t>(n));
    stats.bytes_received += bytes.size();
    if (step_ == Step::stop_settle) {
      stats.bytes_discarded += bytes.size();
      capture(static_cast<std::uint8_t>(RawCaptureKind::discarded), now, bytes);
      continue;
    }
    capture(static_cast<std::uint8_t>(RawCaptureKind::received), now, bytes);
    feed_time_ = now;
    const std::uint64_t records_before = stats.records;
    parser_.feed(bytes, *this);
    tally_.update(parser_, stats);
    if (step_ == Step::streaming && stats.records != records_before) step_deadline_ = now + config_.watchdog_s;
    after_feed(now);
    if (now >= deadline && !(step_ == Step::streaming && queue_.size() > 0)) return Result::timeout;
  }
}

void Is900SerialSource::on_data(const Is900DataEvent& event) {
  if (step_ != Step::streaming) return;  // records before `C` (a box still streaming) make no frames
  assembler_.on_record(event, feed_time_, queue_, mutable_stats());
}

void Is900SerialSource::on_status(const Is900StatusEvent& event) {
  status_ = event;
  status_pending_ = true;
}

void Is900SerialSource::on_output_list(const Is900OutputListEvent& event) {
  list_reply_ = event;
  list_pending_ = true;
}

void Is900SerialSource::on_station_state(const Is900StationStateEvent&) {}
void Is900SerialSource::on_timestamp_mode(const Is900TimestampModeEvent&) {}
void Is900SerialSource::on_text(const Is900TextEvent&) {}

std::unique_ptr<TrackerSource> is900_serial_source_create(const Is900SerialSourceConfig& config,
                                                          SerialTransport& transport, Clock& clock) {
  return std::make_unique<Is900SerialSource>(config, transport, clock);
}

}  // namespace sparsecap::hal
