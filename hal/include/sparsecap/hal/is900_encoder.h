// Encoder of the IS-900 records Is900Parser reads (docs/is900-protocol.md): what an emulator of
// the box sends. Pure, no allocation, no exceptions; every function writes into a caller's span
// and reports the bytes written through out_size.
#pragma once

#include <cstdint>
#include <span>
#include <string_view>

#include "sparsecap/hal/is900_protocol.h"

namespace sparsecap::hal {

/// Values of one data record. Only the items of the output list are written.
struct Is900RecordValues {
  char station = '1';              ///< `1`-`9`, `A`-`C` (lower case accepted, written as given)
  std::uint8_t status = ' ';       ///< status character
  Vec3 position_m = Vec3::Zero();  ///< metres, IS-900 frame; written in the format's units
  /// Written as given by items 11 and 20 (not normalised, sign kept), so tests can send non-unit
  /// or negative-w quaternions; items 4 and 19 write its Euler angles (normalised first).
  Quat orientation = Quat::Identity();
  float timestamp = 0.0f;
  std::uint8_t buttons = 0;
  std::uint8_t joystick_x = 127;
  std::uint8_t joystick_y = 127;
  std::uint8_t tracking_status = 1;  ///< 0 = lost
};

/// Writes one data record of list in format. invalid_argument for a bad station, an empty list,
/// an invalid format, a list with no form in the mode, a value that does not fit its ASCII field
/// or its 16-bit range (position beyond +-3 m), or a non-finite value; capacity_exceeded when
/// out is too short. Angles of item 19 are wrapped into [-180, 180); 16-bit quaternion
/// components are clamped to [-1, 32764/32768].
[[nodiscard]] Result encode_is900_data_record(const Is900RecordValues& values, const Is900OutputList& list,
                                              const Is900Format& format, std::span<std::uint8_t> out, int* out_size);

/// The two encodings of the system status record.
enum class Is900StatusLength : std::uint8_t {
  full,    ///< 55 bytes, the Fastrak layout
  short_,  ///< 54 bytes, later firmware: one of the six blanks after the BIT error is dropped
};

/// Values of a system status record. Layout written: `2`, station, `S`, 3 hex flag characters,
/// bit_error (3), 6 blanks (5 in the short form), firmware (6, right-aligned), system_id (32,
/// left-aligned, padded with blanks), CR LF.
struct Is900StatusValues {
  char station = '1';
  bool binary = true;
  bool centimetres = true;
  bool continuous = false;
  std::uint16_t other_flags = 0;  ///< further flag bits (bits 0, 1 and 3 are ignored here); < 0x1000
  std::string_view bit_error = "000";
  std::string_view firmware = "4.20";
  std::string_view system_id = "IS-900";
};

/// The 12-bit flag value a status record carries.
std::uint16_t is900_status_flags(const Is900StatusValues& values);

/// Writes a status record of 55 or 54 bytes. invalid_argument for a bad station, flags beyond 12
/// bits, a field longer than its width or with a non-printable character; capacity_exceeded
/// when out is too short.
[[nodiscard]] Result encode_is900_status_record(const Is900StatusValues& values, Is900StatusLength length,
                                                std::span<std::uint8_t> out, int* out_size);

/// Writes the reply to `O{n}`: `2`, station, `O`, each code as `%2d`, CR LF. invalid_argument
/// for a bad station, more than kIs900MaxReplyCodes codes or a code above 99.
[[nodiscard]] Result encode_is900_output_list_reply(char station, std::span<const std::uint8_t> codes,
                                                    std::span<std::uint8_t> out, int* out_size);

/// Writes the reply to `l*`: `21l`, flag_count characters (`1` when bit i of enabled_mask is
/// set, else `0`), CR LF. invalid_argument unless 0 <= flag_count <= kIs900StationStateFlags.
[[nodiscard]] Result encode_is900_station_state_reply(std::uint32_t enabled_mask, int flag_count,
                                                      std::span<std::uint8_t> out, int* out_size);

/// Writes the reply to `MS`: `31S`, the mode as 3 upper-case hex characters, CR LF.
/// invalid_argument when mode >= 0x1000.
[[nodiscard]] Result encode_is900_timestamp_mode_reply(std::uint16_t mode, std::span<std::uint8_t> out, int* out_size);

/// Writes any `2`/`3` record: type, station, command, text, CR LF. invalid_argument for a bad
/// type, station or command, or a non-printable character; capacity_exceeded beyond
/// kIs900MaxSystemRecordBytes or out.
[[nodiscard]] Result encode_is900_text_record(char type, char station, char command, std::string_view text,
                                              std::span<std::uint8_t> out, int* out_size);

}  // namespace sparsecap::hal
