// The IS-900 emulator's state machine (docs/is900-emulator.md).
#include "sparsecap/is900_emulator/is900_emulator.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "sparsecap/hal/is900_encoder.h"

namespace sparsecap::emu {
namespace {

constexpr double kNever = std::numeric_limits<double>::infinity();
/// Longest line command kept; longer lines are dropped whole.
constexpr std::size_t kMaxLineBytes = 80;
/// Bytes that start a line command (ended by CR or LF); every other byte is a command by itself.
constexpr std::string_view kLineLeaders = "OlMARBbGNxv";
/// Garbage never contains the bytes that start a record, so each garbage byte is one byte a
/// parser skips.
bool garbage_byte_allowed(std::uint8_t b) { return b != '0' && b != '2' && b != '3'; }

}  // namespace

Is900BoxConfig factory_config(int station_count) {
  Is900BoxConfig c;
  c.format.mode = hal::Is900Mode::ascii;
  c.format.units = hal::Is900Units::inches;
  c.continuous = true;
  c.timestamp_us = false;
  constexpr int kFactoryList[] = {2, 4, 1};
  for (hal::Is900OutputList& list : c.output_lists) (void)list.set(kFactoryList);
  for (int i = 0; i < station_count && i < hal::kIs900MaxStations; ++i) c.enabled_mask |= 1u << i;
  return c;
}

std::array<int, hal::kIs900MaxStations> station_sensors(const Is900EmulatorOptions& options, int sensor_count) {
  if (sensor_count < 1 || sensor_count > kMaxSensors) {
    throw std::invalid_argument("IS-900 emulator: 1 to " + std::to_string(kMaxSensors) + " sensors, not " +
                                std::to_string(sensor_count));
  }
  if (options.stations < 0 || options.stations > sensor_count) {
    throw std::invalid_argument("IS-900 emulator: 1 to " + std::to_string(sensor_count) +
                                " stations (the clip's sensors), not " + std::to_string(options.stations));
  }
  std::array<int, hal::kIs900MaxStations> sensor_of_slot{};
  sensor_of_slot.fill(-1);
  const std::string& ids = options.station_ids;
  if (ids.empty()) {
    const int count = options.stations > 0 ? options.stations : sensor_count;
    for (int i = 0; i < count; ++i) sensor_of_slot[static_cast<std::size_t>(i)] = i;
    return sensor_of_slot;
  }
  if (static_cast<int>(ids.size()) > sensor_count) {
    throw std::invalid_argument("IS-900 emulator: station IDs '" + ids + "': " + std::to_string(ids.size()) +
                                " stations for " + std::to_string(sensor_count) + " sensors");
  }
  if (options.stations != 0 && options.stations != static_cast<int>(ids.size())) {
    throw std::invalid_argument("IS-900 emulator: station IDs '" + ids + "' for a station count of " +
                                std::to_string(options.stations));
  }
  for (std::size_t i = 0; i < ids.size(); ++i) {
    const int slot = hal::is900_station_slot(static_cast<std::uint8_t>(ids[i]));
    if (slot < 0) {
      throw std::invalid_argument("IS-900 emulator: station IDs '" + ids + "': '" + ids[i] +
                                  "' is no station ID (1-9, A-C)");
    }
    if (sensor_of_slot[static_cast<std::size_t>(slot)] >= 0) {
      throw std::invalid_argument("IS-900 emulator: station IDs '" + ids + "': station " + ids[i] + " comes twice");
    }
    sensor_of_slot[static_cast<std::size_t>(slot)] = static_cast<int>(i);
  }
  return sensor_of_slot;
}

Is900Emulator::Is900Emulator(std::vector<TrackerFrame> frames, Is900EmulatorOptions options)
    : frames_(std::move(frames)), options_(std::move(options)), rng_(options_.seed) {
  if (frames_.empty()) throw std::invalid_argument("IS-900 emulator: no frames to play");
  sensor_of_slot_ = station_sensors(options_, frames_.front().sensor_count);
  station_count_ = 0;
  for (const int sensor : sensor_of_slot_) station_count_ += sensor >= 0 ? 1 : 0;
  for (int slot = 0; slot < hal::kIs900MaxStations; ++slot) {
    if (sensor_of_slot_[static_cast<std::size_t>(slot)] >= 0) present_mask_ |= 1u << slot;
  }
  if (options_.baud < 300) throw std::invalid_argument("IS-900 emulator: baud below 300");
  if (!(options_.update_rate_hz > 0.0) || !std::isfinite(options_.update_rate_hz)) {
    throw std::invalid_argument("IS-900 emulator: the update rate must be positive");
  }
  if (!(options_.reboot_s > 0.0)) throw std::invalid_argument("IS-900 emulator: the reboot time must be positive");
  bytes_per_s_ = options_.baud / 10.0;
  if (options_.saved_config) {
    saved_ = *options_.saved_config;
  } else {
    saved_ = factory_config(0);
    saved_.enabled_mask = present_mask_;
  }
  config_ = saved_;
  for (const FaultSpec& f : options_.faults) {
    if (f.kind == FaultKind::reboot) next_reboot_fault_s_.push_back(f.at_s);
  }
  if (const FaultSpec* split = fault(FaultKind::split)) {
    piece_bytes_ = 1 + static_cast<int>(rng_.uniform() * split->max_bytes);
  }
}

const FaultSpec* Is900Emulator::fault(FaultKind kind) const {
  for (const FaultSpec& f : options_.faults) {
    if (f.kind == kind) return &f;
  }
  return nullptr;
}

const TrackerFrame& Is900Emulator::frame_of_cycle(std::uint64_t k) const {
  const std::uint64_t n = frames_.size();
  if (options_.start_on_stream) k = stream_started_ && k >= first_cycle_ ? k - first_cycle_ : 0;
  return frames_[options_.loop ? k % n : std::min(k, n - 1)];
}

bool Is900Emulator::finished() const { return ended_ && queue_.empty() && ready_.empty(); }

bool Is900Emulator::window_active(const FaultSpec& f, double t) const {
  if (t < f.at_s) return false;
  const double since = t - f.at_s;
  return (f.every_s > 0.0 ? std::fmod(since, f.every_s) : since) < f.for_s;
}

bool Is900Emulator::output_blocked(double t) const {
  if (rebooting_ || suspended_) return true;
  for (const FaultSpec& f : options_.faults) {
    if (f.kind == FaultKind::silence && window_active(f, t)) return true;
  }
  return false;
}

bool Is900Emulator::units_command_dropped(double t) const {
  const FaultSpec* f = fault(FaultKind::units_ignored);
  return f != nullptr && t >= f->at_s && (f->for_s <= 0.0 || t < f->at_s + f->for_s) &&
         (f->count <= 0 || stats_.units_ignored < static_cast<std::uint64_t>(f->count));
}

int Is900Emulator::cycle_bytes() const {
  int total = 0;
  for (int slot = 0; slot < hal::kIs900MaxStations; ++slot) {
    if (((config_.enabled_mask & present_mask_) >> slot) & 1u) {
      total += config_.output_lists[slot].record_bytes(config_.format);
    }
  }
  return std::max(total, 1);
}

// ---------------------------------------------------------------------------------------------
// Time
// ---------------------------------------------------------------------------------------------

void Is900Emulator::advance(double now_s, std::vector<std::uint8_t>* out) {
  run_until(now_s);
  if (!ready_.empty()) {
    out->insert(out->end(), ready_.begin(), ready_.end());
    stats_.bytes_sent += ready_.size();
    ++stats_.writes;
    ready_.clear();
  }
}

void Is900Emulator::run_until(double t) {
  if (t < now_) t = now_;
  for (;;) {
    const double cycle_s = static_cast<double>(next_cycle_) / options_.update_rate_hz;
    double event_s = cycle_s;
    if (rebooting_) event_s = std::min(event_s, reboot_end_s_);
    for (const double r : next_reboot_fault_s_) event_s = std::min(event_s, r);
    if (event_s > t) break;
    release(event_s);
    if (rebooting_ && reboot_end_s_ <= event_s) {
      // Back in the saved configuration, clock zeroed, nothing pending.
      rebooting_ = false;
      config_ = saved_;
      timestamp_zero_s_ = reboot_end_s_;
      lost_.fill(false);
      last_release_s_ = wire_free_s_ = event_s;
    }
    std::size_t reboot_index = 0;
    for (const FaultSpec& f : options_.faults) {
      if (f.kind != FaultKind::reboot) continue;
      double& at = next_reboot_fault_s_[reboot_index++];
      if (at <= event_s) {
        if (!rebooting_) start_reboot(at);
        at = f.every_s > 0.0 ? at + f.every_s : kNever;
      }
    }
    if (cycle_s <= event_s) {
      if (!ended_ && config_.continuous && !output_blocked(cycle_s)) {
        // The box skips an update while the previous one is still on the wire (the link, not
        // the tracker, sets the rate when it saturates).
        if (static_cast<int>(queue_.size()) < cycle_bytes()) {
          run_cycle(next_cycle_, cycle_s, false);
        } else {
          ++stats_.cycles_skipped;
        }
      }
      ++next_cycle_;
      if (!options_.loop && next_cycle_ >= frames_.size() + first_cycle_ &&
          (stream_started_ || !options_.start_on_stream))
        ended_ = true;
    }
  }
  release(t);
  now_ = t;
}

void Is900Emulator::release(double t) {
  const FaultSpec* split = fault(FaultKind::split);
  if (queue_.empty() || output_blocked(t) || (split != nullptr && (!ready_.empty() || t < next_piece_s_))) {
    last_release_s_ = std::max(last_release_s_, t);  // the line idles until t
    return;
  }
  // Bytes whose transmission, one after the other from start, completes by t. A byte still
  // in transmission keeps start where it is.
  const double start = std::max(wire_free_s_, last_release_s_);
  if (t <= start) return;
  auto n = static_cast<std::size_t>(std::floor((t - start) * bytes_per_s_ + 1e-9));
  if (split != nullptr) n = std::min(n, static_cast<std::size_t>(piece_bytes_));
  n = std::min(n, queue_.size());
  if (n == 0) return;
  ready_.insert(ready_.end(), queue_.begin(), queue_.begin() + static_cast<std::ptrdiff_t>(n));
  queue_.erase(queue_.begin(), queue_.begin() + static_cast<std::ptrdiff_t>(n));
  wire_free_s_ = start + static_cast<double>(n) / bytes_per_s_;
  if (split != nullptr) {
    next_piece_s_ = wire_free_s_ + rng_.uniform(0.0, split->gap_ms) * 1e-3;
    piece_bytes_ = 1 + static_cast<int>(rng_.uniform() * split->max_bytes);
  }
}

// ---------------------------------------------------------------------------------------------
// Records
// ---------------------------------------------------------------------------------------------

void Is900Emulator::queue_record(std::span<const std::uint8_t> bytes, bool data) {
  if (data) {
    ++stats_.data_records;
  } else {
    ++stats_.system_records;
  }
  queue_.insert(queue_.end(), bytes.begin(), bytes.end());
}

void Is900Emulator::run_cycle(std::uint64_t k, double t, bool polled) {
  const TrackerFrame& frame = frame_of_cycle(k);
  int first_slot = -1;
  for (int slot = 0; slot < hal::kIs900MaxStations; ++slot) {
    if (first_slot < 0 && ((present_mask_ >> slot) & 1u)) first_slot = slot;
    if (((config_.enabled_mask & present_mask_) >> slot) & 1u) queue_data_record(slot, frame, t, polled);
  }
  ++stats_.cycles;
  const FaultSpec* unknown = fault(FaultKind::unknown_station);
  if (unknown != nullptr && rng_.uniform() < unknown->p) {
    // A station nobody configured, with the first station's list so that a parser can frame it.
    const TrackerSample& first = frame.samples[static_cast<std::size_t>(sensor_of_slot_[first_slot])];
    hal::Is900RecordValues v;
    v.station = unknown->station;
    v.position_m = first.position + Vec3(0.5f, 0.0f, 0.0f);
    v.orientation = first.orientation;
    v.timestamp = 0.0f;
    std::array<std::uint8_t, hal::kIs900MaxDataRecordBytes> buffer{};
    int size = 0;
    if (hal::encode_is900_data_record(v, config_.output_lists[first_slot], config_.format, buffer, &size) ==
        Result::ok) {
      queue_.insert(queue_.end(), buffer.begin(), buffer.begin() + size);
      ++stats_.unknown_station_records;
    }
  }
}

void Is900Emulator::queue_data_record(int slot, const TrackerFrame& frame, double t, bool polled) {
  const TrackerSample& sample = frame.samples[static_cast<std::size_t>(sensor_of_slot_[slot])];
  const char id = hal::is900_station_id(slot);
  hal::Is900RecordValues v;
  v.station = id;
  v.position_m = sample.position;
  v.orientation = sample.orientation;
  v.tracking_status = sample.tracked ? options_.tracked_status : 0;
  bool lost = false;
  for (const FaultSpec& f : options_.faults) {
    if (f.kind == FaultKind::lost && f.station == id && window_active(f, t)) lost = true;
  }
  if (lost) {
    if (!lost_[slot]) frozen_position_[slot] = sample.position;
    v.position_m = frozen_position_[slot];
    v.tracking_status = 0;
  }
  lost_[slot] = lost;
  if (v.tracking_status == 0) ++stats_.lost_samples;
  const double since_zero = t - timestamp_zero_s_;
  v.timestamp = static_cast<float>(since_zero * (config_.timestamp_us ? 1e6 : 1e3));

  std::array<std::uint8_t, hal::kIs900MaxDataRecordBytes> buffer{};
  int size = 0;
  if (hal::encode_is900_data_record(v, config_.output_lists[slot], config_.format, buffer, &size) != Result::ok) {
    ++stats_.encode_failures;
    return;
  }
  const FaultSpec* flip = fault(FaultKind::bitflip);
  if (flip != nullptr && rng_.uniform() < flip->p) {
    const auto at = static_cast<std::size_t>(rng_.uniform() * size);
    buffer[at] ^= static_cast<std::uint8_t>(1u << static_cast<int>(rng_.uniform() * 8));
    ++stats_.bit_flips;
  }
  queue_record({buffer.data(), static_cast<std::size_t>(size)}, true);
  if (polled) ++stats_.polled_records;
  const FaultSpec* garbage = fault(FaultKind::garbage);
  if (garbage != nullptr && rng_.uniform() < garbage->p) {
    const int n = 1 + static_cast<int>(rng_.uniform() * garbage->max_bytes);
    for (int i = 0; i < n;) {
      const auto b = static_cast<std::uint8_t>(rng_.uniform() * 256);
      if (!garbage_byte_allowed(b)) continue;
      queue_.push_back(b);
      ++i;
    }
    stats_.garbage_bytes += static_cast<std::uint64_t>(n);
  }
}

void Is900Emulator::reply_status() {
  hal::Is900StatusValues v;
  v.binary = config_.format.mode == hal::Is900Mode::binary;
  v.centimetres = config_.format.units == hal::Is900Units::centimetres;
  v.continuous = config_.continuous;
  v.firmware = "4.20";
  v.system_id = "IS-900 emulator (sparsecap)";
  const auto length =
      fault(FaultKind::short_status) != nullptr ? hal::Is900StatusLength::short_ : hal::Is900StatusLength::full;
  std::array<std::uint8_t, hal::kIs900StatusRecordBytes> buffer{};
  int size = 0;
  if (hal::encode_is900_status_record(v, length, buffer, &size) == Result::ok) {
    queue_record({buffer.data(), static_cast<std::size_t>(size)}, false);
  }
}

// ---------------------------------------------------------------------------------------------
// Commands
// ---------------------------------------------------------------------------------------------

void Is900Emulator::receive(std::span<const std::uint8_t> bytes, double now_s) {
  run_until(now_s);
  const double t = now_;
  for (const std::uint8_t c : bytes) {
    ++stats_.host_bytes;
    command_byte(c, t);
  }
}

void Is900Emulator::start_reboot(double t) {
  rebooting_ = true;
  reboot_end_s_ = t + options_.reboot_s;
  queue_.clear();  // what the UART still held is lost
  in_line_ = false;
  line_.clear();
  suspended_ = false;
  ++stats_.reboots;
}

void Is900Emulator::command_byte(std::uint8_t c, double t) {
  if (rebooting_) return;  // deaf while booting
  switch (c) {
    case 0x19:
      ++stats_.commands;
      start_reboot(t);
      return;  // ^Y
    case 0x13:
      ++stats_.commands;
      suspended_ = true;
      return;  // ^S
    case 0x11:
      ++stats_.commands;
      suspended_ = false;
      return;  // ^Q
    case 0x0B:
      ++stats_.commands;
      saved_ = config_;
      return;  // ^K
    default: break;
  }
  if (in_line_) {
    if (c == '\r' || c == '\n') {
      in_line_ = false;
      line_command(t);
      line_.clear();
    } else if (line_.size() < kMaxLineBytes) {
      line_.push_back(static_cast<char>(c));
    } else {
      in_line_ = false;  // overlong: dropped whole
      line_.clear();
      ++stats_.ignored_commands;
    }
    return;
  }
  if (c == '\r' || c == '\n' || c == ' ') return;
  if (kLineLeaders.find(static_cast<char>(c)) != std::string_view::npos) {
    in_line_ = true;
    line_.assign(1, static_cast<char>(c));
    return;
  }
  ++stats_.commands;
  switch (c) {
    case 'c': config_.continuous = false; break;
    case 'C':
      config_.continuous = true;
      if (options_.start_on_stream && !stream_started_) {
        stream_started_ = true;
        first_cycle_ = next_cycle_;
      }
      break;
    case 'F': config_.format.mode = hal::Is900Mode::ascii; break;
    case 'f': config_.format.mode = hal::Is900Mode::binary; break;
    case 'U':
    case 'u':
      if (units_command_dropped(t)) {
        --stats_.commands;
        ++stats_.units_ignored;
        break;
      }
      config_.format.units = c == 'u' ? hal::Is900Units::centimetres : hal::Is900Units::inches;
      break;
    case 'S': reply_status(); break;
    case 'P': {
      const auto k = static_cast<std::uint64_t>(std::floor(t * options_.update_rate_hz));
      if (!ended_) run_cycle(k, t, true);
      break;
    }
    default:
      --stats_.commands;
      ++stats_.ignored_commands;
      break;
  }
}

void Is900Emulator::line_command(double t) {
  const std::string_view line = line_;
  const auto slot_of = [](char id) { return hal::is900_station_slot(static_cast<std::uint8_t>(id)); };
  std::array<std::uint8_t, 128> buffer{};
  int size = 0;
  const auto reply = [&](Result r) {
    if (r == Result::ok) queue_record({buffer.data(), static_cast<std::size_t>(size)}, false);
  };
  if (line[0] == 'O' && line.size() >= 2 && slot_of(line[1]) >= 0) {
    const int slot = slot_of(line[1]);
    if (line.size() == 2) {
      ++stats_.commands;
      if (fault(FaultKind::no_list_reply) != nullptr) {
        ++stats_.list_queries_unanswered;
        return;
      }
      reply(hal::encode_is900_output_list_reply(hal::is900_station_id(slot), config_.output_lists[slot].codes(), buffer,
                                                &size));
      return;
    }
    if (line[2] == ',') {
      std::vector<int> codes;
      std::size_t pos = 3;
      bool ok = true;
      while (pos <= line.size() && ok) {
        const std::size_t end = std::min(line.find(',', pos), line.size());
        std::string_view item = line.substr(pos, end - pos);
        while (!item.empty() && item.front() == ' ') item.remove_prefix(1);
        while (!item.empty() && item.back() == ' ') item.remove_suffix(1);
        int code = 0;
        const auto [p, ec] = std::from_chars(item.data(), item.data() + item.size(), code);
        ok = ec == std::errc() && p == item.data() + item.size() && !item.empty();
        codes.push_back(code);
        pos = end + 1;
      }
      hal::Is900OutputList list;
      if (ok && list.set(codes) == Result::ok) {
        config_.output_lists[slot] = list;
        ++stats_.commands;
        return;
      }
    }
  } else if (line[0] == 'l' && line == "l*") {
    ++stats_.commands;
    reply(hal::encode_is900_station_state_reply(config_.enabled_mask & present_mask_, hal::kIs900StationStateFlags,
                                                buffer, &size));
    return;
  } else if (line[0] == 'l' && line.size() == 4 && slot_of(line[1]) >= 0 && line[2] == ',' &&
             (line[3] == '0' || line[3] == '1')) {
    ++stats_.commands;
    const std::uint32_t bit = 1u << slot_of(line[1]);
    config_.enabled_mask = line[3] == '1' ? (config_.enabled_mask | bit) : (config_.enabled_mask & ~bit);
    return;
  } else if (line == "MT" || line == "Mt") {
    ++stats_.commands;
    config_.timestamp_us = line == "Mt";
    return;
  } else if (line == "MZ") {
    ++stats_.commands;
    timestamp_zero_s_ = t;
    return;
  } else if (line == "MS") {
    ++stats_.commands;
    reply(hal::encode_is900_timestamp_mode_reply(config_.timestamp_us ? 1 : 0, buffer, &size));
    return;
  }
  ++stats_.ignored_commands;  // alignment, boresight, filters, prediction, malformed lines
}

}  // namespace sparsecap::emu
