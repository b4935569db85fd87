// The IS-900 serial protocol parser (docs/is900-protocol.md). No allocation, no exceptions.
#include "sparsecap/hal/is900_protocol.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstring>

namespace sparsecap::hal {

namespace {

constexpr std::uint8_t kCr = 0x0D;
constexpr std::uint8_t kLf = 0x0A;

bool printable(std::uint8_t c) { return c >= 0x20 && c <= 0x7E; }

int hex_digit(std::uint8_t c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'A' && c <= 'F') return 10 + (c - 'A');
  if (c >= 'a' && c <= 'f') return 10 + (c - 'a');
  return -1;
}

/// Three hex characters as a 12-bit value, -1 when one is no hex digit.
int parse_hex3(const std::uint8_t* p) {
  int value = 0;
  for (int i = 0; i < 3; ++i) {
    const int d = hex_digit(p[i]);
    if (d < 0) return -1;
    value = value * 16 + d;
  }
  return value;
}

/// The field [p, p + width) without leading and trailing spaces; empty when all blank.
struct Trimmed {
  const char* first;
  const char* last;
};
Trimmed trim(const std::uint8_t* p, int width) {
  const char* first = reinterpret_cast<const char*>(p);
  const char* last = first + width;
  while (first < last && *first == ' ') ++first;
  while (last > first && last[-1] == ' ') --last;
  return {first, last};
}

/// An ASCII float field: blanks, optional sign, decimal digits with one optional point, an
/// optional exponent, blanks. False unless the whole field is one finite number.
bool parse_ascii_float(const std::uint8_t* p, int width, float* out) {
  Trimmed t = trim(p, width);
  if (t.first == t.last) return false;
  if (*t.first == '+') ++t.first;
  if (t.first == t.last || *t.first == '+') return false;
  for (const char* c = t.first; c < t.last; ++c) {
    const bool ok = (*c >= '0' && *c <= '9') || *c == '.' || *c == '-' || *c == 'e' || *c == 'E' || *c == '+';
    if (!ok) return false;  // also refuses inf, nan and hex forms
  }
  float value = 0.0f;
  const auto [end, ec] = std::from_chars(t.first, t.last, value, std::chars_format::general);
  if (ec != std::errc() || end != t.last || !std::isfinite(value)) return false;
  *out = value;
  return true;
}

/// An ASCII integer field 0-255 (blanks around decimal digits).
bool parse_ascii_byte(const std::uint8_t* p, int width, std::uint8_t* out) {
  const Trimmed t = trim(p, width);
  if (t.first == t.last) return false;
  for (const char* c = t.first; c < t.last; ++c) {
    if (*c < '0' || *c > '9') return false;
  }
  int value = 0;
  const auto [end, ec] = std::from_chars(t.first, t.last, value);
  if (ec != std::errc() || end != t.last || value > 255) return false;
  *out = static_cast<std::uint8_t>(value);
  return true;
}

/// One `%2d` code of an output-list reply: a blank or a digit, then a digit.
bool parse_code2(const std::uint8_t* p, int* out) {
  const bool first_ok = p[0] == ' ' || (p[0] >= '0' && p[0] <= '9');
  if (!first_ok || p[1] < '0' || p[1] > '9') return false;
  *out = (p[0] == ' ' ? 0 : (p[0] - '0') * 10) + (p[1] - '0');
  return true;
}

float read_float_le(const std::uint8_t* p) {
  const std::uint32_t bits = static_cast<std::uint32_t>(p[0]) | (static_cast<std::uint32_t>(p[1]) << 8) |
                             (static_cast<std::uint32_t>(p[2]) << 16) | (static_cast<std::uint32_t>(p[3]) << 24);
  float value;
  std::memcpy(&value, &bits, sizeof value);
  return value;
}

/// Reads n floats of an item: binary little-endian float32 or ASCII fields of width each.
bool read_floats(const std::uint8_t* p, int n, bool ascii, int width, float* out) {
  for (int i = 0; i < n; ++i) {
    if (ascii) {
      if (!parse_ascii_float(p + i * width, width, &out[i])) return false;
    } else {
      out[i] = read_float_le(p + 4 * i);
      if (!std::isfinite(out[i])) return false;
    }
  }
  return true;
}

/// Reads n byte-sized values 0-255: raw bytes, or ASCII integer fields of width each.
bool read_bytes(const std::uint8_t* p, int n, bool ascii, int width, std::uint8_t* out) {
  for (int i = 0; i < n; ++i) {
    if (ascii) {
      if (!parse_ascii_byte(p + i * width, width, &out[i])) return false;
    } else {
      out[i] = p[i];
    }
  }
  return true;
}

/// Reads n 16-bit values; the item's first byte must carry the sync bit.
bool read_16bit(const std::uint8_t* p, int n, float scale, float* out) {
  if ((p[0] & 0x80u) == 0) return false;
  for (int i = 0; i < n; ++i) out[i] = static_cast<float>(is900_decode16(p[2 * i], p[2 * i + 1])) * scale;
  return true;
}

/// Normalises a raw quaternion, refusing one whose norm is not within tolerance of 1.
bool unit_quaternion(const float* wxyz, float tolerance, Quat* out) {
  const Quat q(wxyz[0], wxyz[1], wxyz[2], wxyz[3]);
  const float n = q.norm();
  if (!std::isfinite(n) || std::fabs(n - 1.0f) > tolerance) return false;
  *out = Quat(q.w() / n, q.x() / n, q.y() / n, q.z() / n);
  return true;
}

/// Decodes the items of one data record whose header and terminator were checked; on failure
/// sets *reason and returns false.
bool decode_items(const std::uint8_t* record, const Is900OutputList& list, const Is900Config& config,
                  Is900DataEvent* ev, Is900Reject* reason) {
  const Is900Format& f = config.format;
  const bool ascii = f.mode == Is900Mode::ascii;
  const float unit = is900_metres_per_unit(f.units);
  const std::uint8_t* p = record + 3;
  for (const std::uint8_t code : list.codes()) {
    float v[4] = {0, 0, 0, 0};
    *reason = Is900Reject::bad_value;
    switch (static_cast<Is900Item>(code)) {
      case Is900Item::space: break;  // checked by Is900OutputList::marks_match
      case Is900Item::crlf: break;
      case Is900Item::position:
        if (!read_floats(p, 3, ascii, kIs900AsciiVectorWidth, v)) return false;
        ev->sample.position = Vec3(v[0], v[1], v[2]) * unit;
        ev->has_position = true;
        break;
      case Is900Item::euler:
        if (!read_floats(p, 3, ascii, kIs900AsciiVectorWidth, v)) return false;
        ev->sample.orientation = is900_quat_from_euler_deg(v[0], v[1], v[2]);
        ev->has_orientation = true;
        break;
      case Is900Item::quaternion:
        if (!read_floats(p, 4, ascii, f.ascii_widths.quaternion_component, v)) return false;
        *reason = Is900Reject::bad_quaternion;
        if (!unit_quaternion(v, config.quaternion_norm_tolerance, &ev->sample.orientation)) return false;
        ev->has_orientation = true;
        break;
      case Is900Item::position16:
        *reason = Is900Reject::bad_sync_bit;
        if (!read_16bit(p, 3, kIs900Position16Scale, v)) return false;
        ev->sample.position = Vec3(v[0], v[1], v[2]);
        ev->has_position = true;
        break;
      case Is900Item::euler16:
        *reason = Is900Reject::bad_sync_bit;
        if (!read_16bit(p, 3, kIs900Angle16Scale, v)) return false;
        ev->sample.orientation = is900_quat_from_euler_deg(v[0], v[1], v[2]);
        ev->has_orientation = true;
        break;
      case Is900Item::quaternion16:
        *reason = Is900Reject::bad_sync_bit;
        if (!read_16bit(p, 4, kIs900Quaternion16Scale, v)) return false;
        *reason = Is900Reject::bad_quaternion;
        if (!unit_quaternion(v, config.quaternion_norm_tolerance, &ev->sample.orientation)) return false;
        ev->has_orientation = true;
        break;
      case Is900Item::timestamp:
        if (!read_floats(p, 1, ascii, kIs900AsciiTimestampWidth, v)) return false;
        ev->timestamp = v[0];
        ev->has_timestamp = true;
        break;
      case Is900Item::buttons:
        if (!read_bytes(p, 1, ascii, f.ascii_widths.buttons, &ev->buttons)) return false;
        ev->has_buttons = true;
        break;
      case Is900Item::joystick: {
        std::uint8_t xy[2];
        if (!read_bytes(p, 2, ascii, f.ascii_widths.joystick_axis, xy)) return false;
        ev->joystick_x = xy[0];
        ev->joystick_y = xy[1];
        ev->has_joystick = true;
        break;
      }
      case Is900Item::tracking_status:
        if (!read_bytes(p, 1, ascii, f.ascii_widths.tracking_status, &ev->tracking_status)) return false;
        ev->has_tracking_status = true;
        break;
    }
    p += is900_item_bytes(code, f);
  }
  ev->sample.tracked = !(ev->has_tracking_status && ev->tracking_status == 0);
  return true;
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Items and lists

bool is900_item_known(int code) {
  switch (code) {
    case 0:
    case 1:
    case 2:
    case 4:
    case 11:
    case 18:
    case 19:
    case 20:
    case 21:
    case 22:
    case 23:
    case 40: return true;
    default: return false;
  }
}

float is900_metres_per_unit(Is900Units units) { return units == Is900Units::inches ? 0.0254f : 0.01f; }

Result Is900Format::validate() const {
  for (const int w : {ascii_widths.quaternion_component, ascii_widths.buttons, ascii_widths.joystick_axis,
                      ascii_widths.tracking_status}) {
    if (w < 2 || w > 16) return Result::invalid_argument;
  }
  return Result::ok;
}

int is900_item_bytes(int code, const Is900Format& format) {
  const bool ascii = format.mode == Is900Mode::ascii;
  const AsciiWidths& w = format.ascii_widths;
  switch (code) {
    case 0: return 1;
    case 1: return 2;
    case 2:
    case 4: return ascii ? 3 * kIs900AsciiVectorWidth : 12;
    case 11: return ascii ? 4 * w.quaternion_component : 16;
    case 18:
    case 19: return ascii ? 0 : 6;
    case 20: return ascii ? 0 : 8;
    case 21: return ascii ? kIs900AsciiTimestampWidth : 4;
    case 22: return ascii ? w.buttons : 1;
    case 23: return ascii ? 2 * w.joystick_axis : 2;
    case 40: return ascii ? w.tracking_status : 1;
    default: return 0;
  }
}

Is900OutputList Is900OutputList::position_quaternion() {
  Is900OutputList list;
  const int codes[] = {2, 11, 1};
  (void)list.set(codes);
  return list;
}

Is900OutputList Is900OutputList::recommended() {
  Is900OutputList list;
  const int codes[] = {2, 11, 21, 40, 1};
  (void)list.set(codes);
  return list;
}

Result Is900OutputList::set(std::span<const int> codes) {
  if (codes.empty()) return Result::invalid_argument;
  if (codes.size() > static_cast<std::size_t>(kIs900MaxOutputItems)) return Result::capacity_exceeded;
  for (const int code : codes) {
    if (!is900_item_known(code)) return Result::invalid_argument;
  }
  for (std::size_t i = 0; i < codes.size(); ++i) codes_[i] = static_cast<std::uint8_t>(codes[i]);
  count_ = static_cast<int>(codes.size());
  return Result::ok;
}

bool Is900OutputList::ends_with_crlf() const {
  return count_ > 0 && codes_[static_cast<std::size_t>(count_ - 1)] == static_cast<std::uint8_t>(Is900Item::crlf);
}

bool Is900OutputList::has_marks() const { return contains(Is900Item::crlf) || contains(Is900Item::space); }

bool Is900OutputList::marks_match(std::span<const std::uint8_t> record, const Is900Format& format) const {
  const int length = record_bytes(format);
  if (length == 0 || record.size() < static_cast<std::size_t>(length)) return false;
  const bool ascii = format.mode == Is900Mode::ascii;
  std::size_t at = 3;
  for (const std::uint8_t code : codes()) {
    const auto n = static_cast<std::size_t>(is900_item_bytes(code, format));
    if (code == static_cast<std::uint8_t>(Is900Item::crlf)) {
      if (record[at] != kCr || record[at + 1] != kLf) return false;
    } else if (code == static_cast<std::uint8_t>(Is900Item::space)) {
      if (record[at] != ' ') return false;
    } else if (ascii) {
      for (std::size_t i = at; i < at + n; ++i) {
        if (!printable(record[i])) return false;
      }
    }
    at += n;
  }
  return true;
}

bool Is900OutputList::contains(Is900Item item) const {
  for (const std::uint8_t c : codes()) {
    if (c == static_cast<std::uint8_t>(item)) return true;
  }
  return false;
}

int Is900OutputList::record_bytes(const Is900Format& format) const {
  if (count_ == 0) return 0;
  int total = 3;
  for (const std::uint8_t c : codes()) {
    const int n = is900_item_bytes(c, format);
    if (n == 0) return 0;
    total += n;
  }
  return total;
}

Quat is900_quat_from_euler_deg(float yaw, float pitch, float roll) {
  return quat_from_euler(EulerOrder::kZYX,
                         Vec3(degrees_to_radians(yaw), degrees_to_radians(pitch), degrees_to_radians(roll)));
}

// ---------------------------------------------------------------------------------------------
// Configuration

Result Is900Config::add_station(char id, const Is900OutputList& list, int sensor_index) {
  const int slot = is900_station_slot(static_cast<std::uint8_t>(id));
  if (slot < 0 || list.size() == 0) return Result::invalid_argument;
  if (sensor_index != kNotMapped && (sensor_index < 0 || sensor_index >= kMaxSensors)) return Result::invalid_argument;
  if (sensor_index != kNotMapped) {
    for (int s = 0; s < kIs900MaxStations; ++s) {
      if (s != slot && stations_[s].configured && stations_[s].sensor_index == sensor_index)
        return Result::invalid_argument;
    }
  }
  stations_[slot] = Station{list, sensor_index, true};
  return Result::ok;
}

Result Is900Config::remove_station(char id) {
  const int slot = is900_station_slot(static_cast<std::uint8_t>(id));
  if (slot < 0 || !stations_[slot].configured) return Result::not_found;
  stations_[slot] = Station{};
  return Result::ok;
}

bool Is900Config::configured(int slot) const {
  return slot >= 0 && slot < kIs900MaxStations && stations_[slot].configured;
}

const Is900OutputList& Is900Config::output_list(int slot) const {
  static const Is900OutputList kEmpty{};
  return configured(slot) ? stations_[slot].list : kEmpty;
}

int Is900Config::sensor_index(int slot) const { return configured(slot) ? stations_[slot].sensor_index : kNotMapped; }

int Is900Config::record_bytes(int slot) const {
  return configured(slot) ? stations_[slot].list.record_bytes(format) : 0;
}

Result Is900Config::validate() const {
  if (format.validate() != Result::ok) return Result::invalid_argument;
  if (!(quaternion_norm_tolerance > 0.0f && quaternion_norm_tolerance <= 0.5f)) return Result::invalid_argument;
  for (int s = 0; s < kIs900MaxStations; ++s) {
    if (!stations_[s].configured) continue;
    const int n = stations_[s].list.record_bytes(format);
    if (n == 0) return Result::invalid_argument;
    if (n > kIs900MaxDataRecordBytes) return Result::capacity_exceeded;
  }
  return Result::ok;
}

// ---------------------------------------------------------------------------------------------
// Events and counters

void Is900EventSink::on_data(const Is900DataEvent&) {}
void Is900EventSink::on_status(const Is900StatusEvent&) {}
void Is900EventSink::on_output_list(const Is900OutputListEvent&) {}
void Is900EventSink::on_station_state(const Is900StationStateEvent&) {}
void Is900EventSink::on_timestamp_mode(const Is900TimestampModeEvent&) {}
void Is900EventSink::on_text(const Is900TextEvent&) {}

const char* describe(Is900Reject reason) {
  switch (reason) {
    case Is900Reject::bad_station: return "no station character after the record type";
    case Is900Reject::bad_terminator: return "no CR LF or space where the output list puts one";
    case Is900Reject::bad_value: return "value not finite, unparsable or out of range";
    case Is900Reject::bad_quaternion: return "quaternion norm too far from 1";
    case Is900Reject::bad_sync_bit: return "16-bit item without its sync bit";
    case Is900Reject::unframed_station: return "record of an unconfigured station without a recognisable length";
    case Is900Reject::bad_system_record: return "system record not printable or too long";
    case Is900Reject::count_: break;
  }
  return "unknown reason";
}

std::uint64_t Is900Counters::rejected_total() const {
  std::uint64_t total = 0;
  for (const std::uint64_t n : rejected) total += n;
  return total;
}

// ---------------------------------------------------------------------------------------------
// Parser

Result Is900Parser::configure(const Is900Config& config) {
  const Result r = config.validate();
  if (r != Result::ok) return r;
  config_ = config;
  return Result::ok;
}

void Is900Parser::reset() {
  counters_ = Is900Counters{};
  begin_ = end_ = 0;
  in_sync_ = true;
}

void Is900Parser::feed(std::span<const std::uint8_t> bytes, Is900EventSink& sink) {
  counters_.bytes_received += bytes.size();
  std::size_t next = 0;
  while (next < bytes.size()) {
    if (begin_ > 0) {  // compact: the waiting bytes move to the front
      std::memmove(buffer_.data(), buffer_.data() + begin_, static_cast<std::size_t>(end_ - begin_));
      end_ -= begin_;
      begin_ = 0;
    }
    const std::size_t room = buffer_.size() - static_cast<std::size_t>(end_);
    const std::size_t n = std::min(room, bytes.size() - next);
    std::memcpy(buffer_.data() + end_, bytes.data() + next, n);
    end_ += static_cast<int>(n);
    next += n;
    while (step(sink) != Step::need_more) {
    }
  }
}

void Is900Parser::consume(int n, std::uint64_t* counter) {
  begin_ += n;
  *counter += static_cast<std::uint64_t>(n);
  in_sync_ = true;
}

void Is900Parser::deliver_system(int length) {
  ++counters_.status_records;
  consume(length, &counters_.bytes_in_records);
}

void Is900Parser::slide(Is900Reject* reason) {
  if (reason != nullptr) ++counters_.rejected[static_cast<std::size_t>(*reason)];
  if (in_sync_) ++counters_.resyncs;
  in_sync_ = false;
  ++begin_;
  ++counters_.bytes_skipped;
}

Is900Parser::Step Is900Parser::step(Is900EventSink& sink) {
  if (begin_ == end_) return Step::need_more;
  const std::uint8_t* r = buffer_.data() + begin_;
  if (r[0] != '0' && r[0] != '2' && r[0] != '3') {
    slide(nullptr);
    return Step::slid;
  }
  if (end_ - begin_ < 2) return Step::need_more;
  const int slot = is900_station_slot(r[1]);
  if (slot < 0) return reject(Is900Reject::bad_station);
  return r[0] == '0' ? data_record(slot, sink) : system_record(slot, sink);
}

Is900Parser::Step Is900Parser::reject(Is900Reject reason) {
  slide(&reason);
  return Step::slid;
}

Is900Parser::Step Is900Parser::skip_unknown_station(int length) {
  ++counters_.unknown_station_records;
  consume(length, &counters_.bytes_in_unknown_station_records);
  return Step::consumed;
}

Is900Parser::Step Is900Parser::data_record(int slot, Is900EventSink& sink) {
  const std::uint8_t* r = buffer_.data() + begin_;
  const int avail = end_ - begin_;
  if (!config_.configured(slot)) {
    // Unconfigured station: its length is unknown. It is taken to have the length of one of
    // the configured lists: the shortest whose marks (CR LF and space items) sit where that
    // list puts them. An ASCII record no list frames ends at its first CR LF.
    constexpr Is900Reject kUnframed = Is900Reject::unframed_station;
    int length = 0;
    int previous = 0;
    for (;;) {  // candidate lengths in ascending order
      int candidate = 0;
      for (int s = 0; s < kIs900MaxStations; ++s) {
        const int n = config_.record_bytes(s);
        if (n > previous && (candidate == 0 || n < candidate)) candidate = n;
      }
      if (candidate == 0) break;
      if (avail < candidate) return Step::need_more;
      const std::span<const std::uint8_t> record(r, static_cast<std::size_t>(candidate));
      for (int s = 0; s < kIs900MaxStations && length == 0; ++s) {
        const Is900OutputList& list = config_.output_list(s);
        if (config_.record_bytes(s) == candidate && list.has_marks() && list.marks_match(record, config_.format)) {
          length = candidate;
        }
      }
      if (length != 0) break;
      previous = candidate;
    }
    if (length == 0 && config_.format.mode == Is900Mode::ascii) {
      const int limit = std::min(avail, kIs900MaxDataRecordBytes);
      for (int i = 3; i < limit && length == 0; ++i) {
        const bool cr_before_lf = r[i] == kCr && (i + 1 >= avail || r[i + 1] == kLf);
        if (r[i] == kLf && r[i - 1] == kCr) {
          length = i + 1;
        } else if (!printable(r[i]) && !cr_before_lf) {
          return reject(kUnframed);
        }
      }
      if (length == 0) return avail < kIs900MaxDataRecordBytes ? Step::need_more : reject(kUnframed);
    }
    if (length == 0) return reject(kUnframed);
    return skip_unknown_station(length);
  }

  const int length = config_.record_bytes(slot);
  if (avail < length) return Step::need_more;
  if (!config_.output_list(slot).marks_match({r, static_cast<std::size_t>(length)}, config_.format)) {
    return reject(Is900Reject::bad_terminator);
  }
  Is900DataEvent ev;
  ev.station = is900_station_id(slot);
  ev.sensor_index = config_.sensor_index(slot);
  ev.status = r[2];
  Is900Reject reason = Is900Reject::bad_value;
  if (!decode_items(r, config_.output_list(slot), config_, &ev, &reason)) return reject(reason);
  if (ev.sensor_index == Is900Config::kNotMapped) return skip_unknown_station(length);
  ++counters_.records_accepted;
  consume(length, &counters_.bytes_in_records);
  sink.on_data(ev);
  return Step::consumed;
}

Is900Parser::Step Is900Parser::system_record(int slot, Is900EventSink& sink) {
  const std::uint8_t* r = buffer_.data() + begin_;
  const int avail = end_ - begin_;
  constexpr Is900Reject kBad = Is900Reject::bad_system_record;
  int length = 0;
  const int limit = std::min(avail, kIs900MaxSystemRecordBytes);
  for (int i = 2; i < limit; ++i) {
    if (i > 2 && r[i] == kLf) {
      length = i + 1;
      break;
    }
    // The command byte (index 2) must be printable; CR is allowed only right before LF.
    const bool cr_before_lf = i > 2 && r[i] == kCr && (i + 1 >= avail || r[i + 1] == kLf);
    if (!printable(r[i]) && !cr_before_lf) return reject(kBad);
  }
  if (length == 0) return avail < kIs900MaxSystemRecordBytes ? Step::need_more : reject(kBad);
  const int text_end = r[length - 2] == kCr ? length - 2 : length - 1;  // CR LF, or a bare LF
  const std::uint8_t type = r[0];
  const char station = is900_station_id(slot);
  const std::uint8_t command = r[2];
  const int body = text_end - 3;  // characters after type, station, command
  const std::uint8_t* b = r + 3;
  bool delivered = false;

  if (type == '2' && command == 'S' && (length == kIs900StatusRecordBytes || length == kIs900StatusRecordBytesShort) &&
      body >= 3) {
    const int flags = parse_hex3(b);
    if (flags >= 0) {
      Is900StatusEvent ev;
      ev.station = station;
      ev.flags = static_cast<std::uint16_t>(flags);
      ev.binary = (flags & 0x1) != 0;
      ev.centimetres = (flags & 0x2) != 0;
      ev.continuous = (flags & 0x8) != 0;
      ev.record_bytes = length;
      ev.text_length = body - 3;
      std::memcpy(ev.text.data(), b + 3, static_cast<std::size_t>(ev.text_length));
      if (config_.follow_status_units) {
        config_.format.units = ev.centimetres ? Is900Units::centimetres : Is900Units::inches;
      }
      deliver_system(length);
      sink.on_status(ev);
      delivered = true;
    }
  } else if (type == '2' && command == 'O' && body % 2 == 0 && body / 2 <= kIs900MaxReplyCodes) {
    Is900OutputListEvent ev;
    ev.station = station;
    bool ok = true;
    for (int i = 0; i < body / 2 && ok; ++i) {
      ok = parse_code2(b + 2 * i, &ev.codes[static_cast<std::size_t>(i)]);
    }
    if (ok) {
      ev.code_count = body / 2;
      deliver_system(length);
      sink.on_output_list(ev);
      delivered = true;
    }
  } else if (type == '2' && command == 'l' && body <= kIs900StationStateFlags) {
    Is900StationStateEvent ev;
    ev.station = station;
    ev.flag_count = body;
    for (int i = 0; i < body; ++i) {
      ev.flags[static_cast<std::size_t>(i)] = static_cast<char>(b[i]);
      if (b[i] == '1') ev.enabled_mask |= 1u << i;
    }
    deliver_system(length);
    sink.on_station_state(ev);
    delivered = true;
  } else if (type == '3' && command == 'S' && body == 3 && parse_hex3(b) >= 0) {
    Is900TimestampModeEvent ev;
    ev.station = station;
    ev.mode = static_cast<std::uint16_t>(parse_hex3(b));
    deliver_system(length);
    sink.on_timestamp_mode(ev);
    delivered = true;
  }
  if (!delivered) {
    Is900TextEvent ev;
    ev.type = type;
    ev.station = r[1];
    ev.command = command;
    ev.text_length = text_end;
    std::memcpy(ev.text.data(), r, static_cast<std::size_t>(text_end));
    deliver_system(length);
    sink.on_text(ev);
  }
  return Step::consumed;
}

}  // namespace sparsecap::hal
