// The IS-900 record encoder (docs/is900-protocol.md). No allocation, no exceptions.
#include "sparsecap/hal/is900_encoder.h"

#include <charconv>
#include <cmath>
#include <cstring>

namespace sparsecap::hal {

namespace {

/// Three upper-case hex characters of a 12-bit value.
void hex3_text(unsigned value, char* out) {
  constexpr char kHex[] = "0123456789ABCDEF";
  for (int i = 0; i < 3; ++i) out[i] = kHex[(value >> (8 - 4 * i)) & 0xFu];
}

/// The failure of a reply whose arguments are refused before anything is written.
Result refuse(int* out_size) {
  if (out_size != nullptr) *out_size = 0;
  return Result::invalid_argument;
}

/// Appends to a caller's span; remembers the first failure and then writes nothing more.
class Writer {
 public:
  explicit Writer(std::span<std::uint8_t> out) : out_(out) {}

  void byte(std::uint8_t b) {
    if (result_ != Result::ok) return;
    if (size_ >= out_.size()) {
      result_ = Result::capacity_exceeded;
      return;
    }
    out_[size_++] = b;
  }
  void bytes(const void* p, std::size_t n) {
    const auto* b = static_cast<const std::uint8_t*>(p);
    for (std::size_t i = 0; i < n; ++i) byte(b[i]);
  }
  void repeat(std::uint8_t b, int n) {
    for (int i = 0; i < n; ++i) byte(b);
  }
  /// Writes text right-aligned in width blanks; invalid_argument when it does not fit.
  void right_aligned(const char* text, int length, int width) {
    if (length > width) return fail(Result::invalid_argument);
    repeat(' ', width - length);
    bytes(text, static_cast<std::size_t>(length));
  }
  /// Writes a printable field left-aligned (or right-aligned) in width blanks.
  void field(std::string_view text, int width, bool right) {
    for (const char c : text) {
      if (c < 0x20 || c > 0x7E) return fail(Result::invalid_argument);
    }
    if (static_cast<int>(text.size()) > width) return fail(Result::invalid_argument);
    if (right) repeat(' ', width - static_cast<int>(text.size()));
    bytes(text.data(), text.size());
    if (!right) repeat(' ', width - static_cast<int>(text.size()));
  }
  /// `%{width}.{precision}f`, lowering the precision until the value fits the width.
  void ascii_float(float value, int width, int precision) {
    if (!std::isfinite(value)) return fail(Result::invalid_argument);
    char text[64];
    for (int p = precision; p >= 0; --p) {
      const auto [end, ec] = std::to_chars(text, text + sizeof text, value, std::chars_format::fixed, p);
      if (ec == std::errc() && end - text <= width) return right_aligned(text, static_cast<int>(end - text), width);
    }
    fail(Result::invalid_argument);
  }
  /// `%{width}d`.
  void ascii_int(int value, int width) {
    char text[16];
    const auto [end, ec] = std::to_chars(text, text + sizeof text, value);
    if (ec != std::errc()) return fail(Result::invalid_argument);
    right_aligned(text, static_cast<int>(end - text), width);
  }
  void float_le(float value) {
    if (!std::isfinite(value)) return fail(Result::invalid_argument);
    std::uint32_t bits;
    std::memcpy(&bits, &value, sizeof bits);
    for (int i = 0; i < 4; ++i) byte(static_cast<std::uint8_t>(bits >> (8 * i)));
  }
  /// One 16-bit value of count c (a multiple of 4 of the decoded int16 / 4, in [-8192, 8191]).
  void value16(int c, bool first_of_item) {
    const auto u = static_cast<std::uint32_t>(c) & 0x3FFFu;
    byte(static_cast<std::uint8_t>((first_of_item ? 0x80u : 0u) | (u & 0x7Fu)));
    byte(static_cast<std::uint8_t>(u >> 7));
  }
  void hex3(unsigned value) {
    char text[3];
    hex3_text(value, text);
    bytes(text, 3);
  }
  void crlf() {
    byte(0x0D);
    byte(0x0A);
  }
  void fail(Result r) {
    if (result_ == Result::ok) result_ = r;
  }

  Result finish(int* out_size) const {
    if (out_size != nullptr) *out_size = result_ == Result::ok ? static_cast<int>(size_) : 0;
    return result_;
  }

 private:
  std::span<std::uint8_t> out_;
  std::size_t size_ = 0;
  Result result_ = Result::ok;
};

enum class Range16 : std::uint8_t { fail, clamp, wrap };

/// The 16-bit count (decoded value / 4) of value at scale; false when out of range and not
/// clamped or wrapped.
bool count16(float value, float scale, Range16 range, int* out) {
  if (!std::isfinite(value)) return false;
  long c = std::lround(static_cast<double>(value) / static_cast<double>(scale) / 4.0);
  if (range == Range16::wrap) c = ((c + 8192) % 16384 + 16384) % 16384 - 8192;
  if (c < -8192 || c > 8191) {
    if (range != Range16::clamp) return false;
    c = c < 0 ? -8192 : 8191;
  }
  *out = static_cast<int>(c);
  return true;
}

void write16(Writer& w, const float* values, int n, float scale, Range16 range) {
  for (int i = 0; i < n; ++i) {
    int c = 0;
    if (!count16(values[i], scale, range, &c)) return w.fail(Result::invalid_argument);
    w.value16(c, i == 0);
  }
}

void write_floats(Writer& w, const float* values, int n, bool ascii, int width, int precision) {
  for (int i = 0; i < n; ++i) {
    if (ascii) {
      w.ascii_float(values[i], width, precision);
    } else {
      w.float_le(values[i]);
    }
  }
}

void write_byte_item(Writer& w, std::uint8_t value, bool ascii, int width) {
  if (ascii) {
    w.ascii_int(value, width);
  } else {
    w.byte(value);
  }
}

bool valid_station(char station) { return is900_station_slot(static_cast<std::uint8_t>(station)) >= 0; }

}  // namespace

Result encode_is900_data_record(const Is900RecordValues& values, const Is900OutputList& list, const Is900Format& format,
                                std::span<std::uint8_t> out, int* out_size) {
  Writer w(out);
  if (!valid_station(values.station) || list.size() == 0 || format.validate() != Result::ok ||
      list.record_bytes(format) == 0) {
    w.fail(Result::invalid_argument);
    return w.finish(out_size);
  }
  const bool ascii = format.mode == Is900Mode::ascii;
  const AsciiWidths& aw = format.ascii_widths;
  const float per_unit = 1.0f / is900_metres_per_unit(format.units);
  const Quat& q = values.orientation;
  const float pos_units[3] = {values.position_m.x() * per_unit, values.position_m.y() * per_unit,
                              values.position_m.z() * per_unit};
  const float pos_m[3] = {values.position_m.x(), values.position_m.y(), values.position_m.z()};
  const float wxyz[4] = {q.w(), q.x(), q.y(), q.z()};
  const Vec3 ypr = euler_from_quat(EulerOrder::kZYX, q.normalized()) * radians_to_degrees(1.0f);
  const float euler[3] = {ypr.x(), ypr.y(), ypr.z()};

  w.byte('0');
  w.byte(static_cast<std::uint8_t>(values.station));
  w.byte(values.status);
  for (const std::uint8_t code : list.codes()) {
    switch (static_cast<Is900Item>(code)) {
      case Is900Item::space: w.byte(' '); break;
      case Is900Item::crlf: w.crlf(); break;
      case Is900Item::position: write_floats(w, pos_units, 3, ascii, kIs900AsciiVectorWidth, 2); break;
      case Is900Item::euler: write_floats(w, euler, 3, ascii, kIs900AsciiVectorWidth, 2); break;
      case Is900Item::quaternion:
        write_floats(w, wxyz, 4, ascii, aw.quaternion_component, aw.quaternion_component - 3);
        break;
      case Is900Item::position16: write16(w, pos_m, 3, kIs900Position16Scale, Range16::fail); break;
      case Is900Item::euler16: write16(w, euler, 3, kIs900Angle16Scale, Range16::wrap); break;
      case Is900Item::quaternion16: write16(w, wxyz, 4, kIs900Quaternion16Scale, Range16::clamp); break;
      case Is900Item::timestamp: write_floats(w, &values.timestamp, 1, ascii, kIs900AsciiTimestampWidth, 3); break;
      case Is900Item::buttons: write_byte_item(w, values.buttons, ascii, aw.buttons); break;
      case Is900Item::joystick:
        write_byte_item(w, values.joystick_x, ascii, aw.joystick_axis);
        write_byte_item(w, values.joystick_y, ascii, aw.joystick_axis);
        break;
      case Is900Item::tracking_status: write_byte_item(w, values.tracking_status, ascii, aw.tracking_status); break;
    }
  }
  return w.finish(out_size);
}

std::uint16_t is900_status_flags(const Is900StatusValues& values) {
  auto flags = static_cast<std::uint16_t>(values.other_flags & ~0xBu);
  if (values.binary) flags |= 0x1u;
  if (values.centimetres) flags |= 0x2u;
  if (values.continuous) flags |= 0x8u;
  return flags;
}

Result encode_is900_status_record(const Is900StatusValues& values, Is900StatusLength length,
                                  std::span<std::uint8_t> out, int* out_size) {
  Writer w(out);
  if (!valid_station(values.station) || values.other_flags >= 0x1000) w.fail(Result::invalid_argument);
  w.byte('2');
  w.byte(static_cast<std::uint8_t>(values.station));
  w.byte('S');
  w.hex3(is900_status_flags(values));
  w.field(values.bit_error, 3, false);
  w.repeat(' ', length == Is900StatusLength::full ? 6 : 5);
  w.field(values.firmware, 6, true);
  w.field(values.system_id, 32, false);
  w.crlf();
  return w.finish(out_size);
}

Result encode_is900_text_record(char type, char station, char command, std::string_view text,
                                std::span<std::uint8_t> out, int* out_size) {
  Writer w(out);
  const bool printable_command = command >= 0x21 && command <= 0x7E;
  if ((type != '2' && type != '3') || !valid_station(station) || !printable_command) {
    w.fail(Result::invalid_argument);
  }
  if (static_cast<int>(text.size()) + 5 > kIs900MaxSystemRecordBytes) w.fail(Result::capacity_exceeded);
  w.byte(static_cast<std::uint8_t>(type));
  w.byte(static_cast<std::uint8_t>(station));
  w.byte(static_cast<std::uint8_t>(command));
  w.field(text, static_cast<int>(text.size()), false);
  w.crlf();
  return w.finish(out_size);
}

Result encode_is900_output_list_reply(char station, std::span<const std::uint8_t> codes, std::span<std::uint8_t> out,
                                      int* out_size) {
  char text[2 * kIs900MaxReplyCodes];
  if (codes.size() > static_cast<std::size_t>(kIs900MaxReplyCodes)) return refuse(out_size);
  for (std::size_t i = 0; i < codes.size(); ++i) {
    if (codes[i] > 99) return refuse(out_size);
    text[2 * i] = codes[i] >= 10 ? static_cast<char>('0' + codes[i] / 10) : ' ';
    text[2 * i + 1] = static_cast<char>('0' + codes[i] % 10);
  }
  return encode_is900_text_record('2', station, 'O', std::string_view(text, 2 * codes.size()), out, out_size);
}

Result encode_is900_station_state_reply(std::uint32_t enabled_mask, int flag_count, std::span<std::uint8_t> out,
                                        int* out_size) {
  if (flag_count < 0 || flag_count > kIs900StationStateFlags) return refuse(out_size);
  char text[kIs900StationStateFlags];
  for (int i = 0; i < flag_count; ++i) text[i] = ((enabled_mask >> i) & 1u) != 0 ? '1' : '0';
  return encode_is900_text_record('2', '1', 'l', std::string_view(text, static_cast<std::size_t>(flag_count)), out,
                                  out_size);
}

Result encode_is900_timestamp_mode_reply(std::uint16_t mode, std::span<std::uint8_t> out, int* out_size) {
  if (mode >= 0x1000) return refuse(out_size);
  char text[3];
  hex3_text(mode, text);
  return encode_is900_text_record('3', '1', 'S', std::string_view(text, 3), out, out_size);
}

}  // namespace sparsecap::hal
