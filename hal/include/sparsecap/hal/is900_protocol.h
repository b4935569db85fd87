// The InterSense IS-900 serial host protocol, pure: bytes in, events out (docs/is900-protocol.md,
// the protocol facts in ../shared/docs/is900.md). Nothing here does I/O, allocates, or throws;
// every buffer has a compile-time capacity. The encoder of the same formats is is900_encoder.h.
//
// Choices for the items the public sources leave open (also in docs/is900-protocol.md):
//   - ASCII widths (configurable in AsciiWidths, these are the defaults): quaternion 4 x 7 chars
//     (%7.4f), buttons 4 chars (%4d), joystick 2 x 4 chars (%4d%4d), tracking status 4 chars
//     (%4d). Position and Euler are 3 x 7 (%7.2f), the timestamp 14 (%14.3f), as documented.
//   - The system status record is accepted at 55 or 54 bytes; it is only checked to start with
//     `2`, a station character and `S` and to end in LF. The encoder's 54-byte variant drops one
//     of the six blanks between the BIT error field and the firmware version.
//   - Several items giving the same quantity in one list (e.g. 2 and 18): the last one wins.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>

#include "sparsecap/core/limits.h"
#include "sparsecap/core/math.h"
#include "sparsecap/core/result.h"
#include "sparsecap/core/tracker_sample.h"

namespace sparsecap::hal {

// ---------------------------------------------------------------------------------------------
// Bounds
// ---------------------------------------------------------------------------------------------

/// Stations one IS-900 addresses: IDs `1`-`9` then `A`-`C`.
inline constexpr int kIs900MaxStations = 12;
/// Most items in one station's output list, the final CR LF item included.
inline constexpr int kIs900MaxOutputItems = 16;
/// Longest data record the parser frames (header, items, CR LF); longer configurations are
/// refused with Result::capacity_exceeded.
inline constexpr int kIs900MaxDataRecordBytes = 256;
/// Longest `2`/`3` (system) record, LF included. Longer candidates are rejected.
inline constexpr int kIs900MaxSystemRecordBytes = 96;
/// Longest record of either kind.
inline constexpr int kIs900MaxRecordBytes =
    kIs900MaxDataRecordBytes > kIs900MaxSystemRecordBytes ? kIs900MaxDataRecordBytes : kIs900MaxSystemRecordBytes;
/// Most `%2d` codes an output-list reply carries.
inline constexpr int kIs900MaxReplyCodes = 32;
/// Flag characters of an `l*` reply (`21l`).
inline constexpr int kIs900StationStateFlags = 32;
/// The two lengths of the system status record (`2?S`), LF included.
inline constexpr int kIs900StatusRecordBytes = 55;
inline constexpr int kIs900StatusRecordBytesShort = 54;

// ---------------------------------------------------------------------------------------------
// Stations
// ---------------------------------------------------------------------------------------------

/// Slot 0-11 of a station character (`1`-`9` -> 0-8, `A`-`C` or `a`-`c` -> 9-11), -1 for any
/// other byte.
constexpr int is900_station_slot(std::uint8_t c) {
  if (c >= '1' && c <= '9') return c - '1';
  if (c >= 'A' && c <= 'C') return 9 + (c - 'A');
  if (c >= 'a' && c <= 'c') return 9 + (c - 'a');
  return -1;
}

/// The canonical (upper case) station character of a slot 0-11; 0 for any other slot.
constexpr char is900_station_id(int slot) {
  if (slot >= 0 && slot < 9) return static_cast<char>('1' + slot);
  if (slot >= 9 && slot < kIs900MaxStations) return static_cast<char>('A' + (slot - 9));
  return 0;
}

// ---------------------------------------------------------------------------------------------
// Output lists
// ---------------------------------------------------------------------------------------------

/// Item codes of an output list (`O{n},i1,i2,...`) this implementation knows.
enum class Is900Item : std::uint8_t {
  space = 0,             ///< one space character
  crlf = 1,              ///< CR LF: usually last (a framing mark), allowed anywhere
  position = 2,          ///< x, y, z in the configured units
  euler = 4,             ///< yaw, pitch, roll in degrees, R = Rz(yaw) Ry(pitch) Rx(roll)
  quaternion = 11,       ///< w, x, y, z
  position16 = 18,       ///< 16-bit x, y, z, +-3 m (binary only)
  euler16 = 19,          ///< 16-bit yaw, pitch, roll, +-180 deg (binary only)
  quaternion16 = 20,     ///< 16-bit w, x, y, z (binary only)
  timestamp = 21,        ///< ms after MT, us after Mt (float32)
  buttons = 22,          ///< button bitmask 0-255
  joystick = 23,         ///< joystick x, y, 0-255 each, 127 centre
  tracking_status = 40,  ///< 0-255, 0 = tracking lost
};

/// True when code is one of the Is900Item values.
bool is900_item_known(int code);

/// Record encoding, as set by `f` (binary) and `F` (ASCII).
enum class Is900Mode : std::uint8_t { binary, ascii };
/// Position units, as set by `u` (centimetres) and `U` (inches).
enum class Is900Units : std::uint8_t { centimetres, inches };

/// Metres per position unit: 0.01 for centimetres, 0.0254 for inches.
float is900_metres_per_unit(Is900Units units);

/// ASCII field widths of the items whose width no public source settles. Each is in [2, 16].
struct AsciiWidths {
  int quaternion_component = 7;  ///< per component; 4 components
  int buttons = 4;
  int joystick_axis = 4;  ///< per axis; 2 axes
  int tracking_status = 4;
};

/// Fixed ASCII widths the sources document: 7 per position or Euler component, 14 for the
/// timestamp.
inline constexpr int kIs900AsciiVectorWidth = 7;
inline constexpr int kIs900AsciiTimestampWidth = 14;

/// How records are written: mode, units, and the ASCII widths.
struct Is900Format {
  Is900Mode mode = Is900Mode::binary;
  Is900Units units = Is900Units::centimetres;
  AsciiWidths ascii_widths{};

  /// invalid_argument when an ASCII width is outside [2, 16].
  [[nodiscard]] Result validate() const;
};

/// Bytes item code takes in a record in this mode; 0 when the code is unknown or has no form in
/// this mode (16-bit items in ASCII).
int is900_item_bytes(int code, const Is900Format& format);

/// One station's output list: item codes in record order. The box takes any list of items; the
/// recommended lists end with 1 (CR LF), VRPN's driver ends its list with 0 (a space) instead.
/// Records are framed by the list's length; its CR LF and space items are the marks a framer
/// checks (a list with neither is checked by its values only).
class Is900OutputList {
 public:
  /// The list `2,11,1` (position, quaternion, CR LF): the example of the protocol notes.
  static Is900OutputList position_quaternion();
  /// The recommended list `2,11,21,40,1`: position, quaternion, timestamp, tracking status.
  static Is900OutputList recommended();

  /// Sets the codes, in any order, CR LF (1) and space (0) anywhere or nowhere. Fails with
  /// invalid_argument (list unchanged) when a code is unknown or the list is empty;
  /// capacity_exceeded beyond kIs900MaxOutputItems codes.
  [[nodiscard]] Result set(std::span<const int> codes);

  int size() const { return count_; }
  std::span<const std::uint8_t> codes() const { return {codes_.data(), static_cast<std::size_t>(count_)}; }
  /// True when the list contains code.
  bool contains(Is900Item item) const;
  /// True when the last item is 1 (CR LF).
  bool ends_with_crlf() const;
  /// True when the list has a CR LF or a space item: something a framer can check.
  bool has_marks() const;
  /// True when record (at least record_bytes(format) bytes, from the leading `0`) holds CR LF
  /// at every CR LF item, a blank at every space item (binary too: the box sends 0x20) and, in
  /// ASCII, printable characters in every other item. False for a shorter record or a list
  /// with no form in the mode.
  bool marks_match(std::span<const std::uint8_t> record, const Is900Format& format) const;

  /// Record length in bytes (3 header bytes and every item); 0 when empty or when an item has
  /// no form in this mode.
  int record_bytes(const Is900Format& format) const;

 private:
  std::array<std::uint8_t, kIs900MaxOutputItems> codes_{};
  int count_ = 0;
};

// ---------------------------------------------------------------------------------------------
// Configuration
// ---------------------------------------------------------------------------------------------

/// What the parser knows about the link: mode, units, widths, and which station IDs are
/// configured with which output list and which sensor they feed.
class Is900Config {
 public:
  /// Sensor index of a station whose records are framed (its list is known) but not decoded:
  /// they are skipped and counted as unknown-station records.
  static constexpr int kNotMapped = -1;

  Is900Format format{};
  /// A decoded quaternion is accepted when | |q| - 1 | <= this, then normalised.
  float quaternion_norm_tolerance = 0.05f;
  /// When true, a decoded system status record sets format.units to the units it reports (the
  /// "confirmed" units); when false (default) the configured units stay and the driver compares.
  bool follow_status_units = false;

  /// Configures station id (`1`-`9`, `A`-`C`, lower case accepted) with its output list and the
  /// sensor index 0..kMaxSensors-1 it feeds (or kNotMapped). Reconfiguring a station replaces
  /// it. invalid_argument for a bad id, sensor index, empty list, or a sensor index already
  /// used by another station. Lengths are checked by validate() (Is900Parser::configure).
  [[nodiscard]] Result add_station(char id, const Is900OutputList& list, int sensor_index);
  /// Forgets station id; not_found when it was not configured.
  [[nodiscard]] Result remove_station(char id);

  /// True when station slot (is900_station_slot) is configured.
  bool configured(int slot) const;
  /// The output list of a configured slot (an empty list otherwise).
  const Is900OutputList& output_list(int slot) const;
  /// Sensor index of a configured slot, kNotMapped otherwise.
  int sensor_index(int slot) const;
  /// Record length of a configured slot in the current format, 0 otherwise.
  int record_bytes(int slot) const;

  /// invalid_argument when the format is invalid, the tolerance is not in (0, 0.5], or a
  /// station's list has no form in the mode (16-bit items in ASCII); capacity_exceeded when a
  /// station's record does not fit kIs900MaxDataRecordBytes.
  [[nodiscard]] Result validate() const;

 private:
  struct Station {
    Is900OutputList list{};
    int sensor_index = kNotMapped;
    bool configured = false;
  };
  std::array<Station, kIs900MaxStations> stations_{};
};

// ---------------------------------------------------------------------------------------------
// Events
// ---------------------------------------------------------------------------------------------

/// One decoded data record (`0`). sample holds the position in metres in the IS-900 reference
/// frame (X forward, Y right, Z down) and the normalised orientation (sensor to reference);
/// sample.tracked is false when the record carried tracking status 0, true otherwise.
struct Is900DataEvent {
  char station = 0;           ///< canonical station ID (`1`-`9`, `A`-`C`)
  int sensor_index = 0;       ///< from the configuration
  std::uint8_t status = ' ';  ///< the record's status character, as received
  TrackerSample sample{};
  bool has_position = false;     ///< item 2 or 18 present (else position is zero)
  bool has_orientation = false;  ///< item 4, 11, 19 or 20 present (else identity)
  bool has_timestamp = false;
  bool has_buttons = false;
  bool has_joystick = false;
  bool has_tracking_status = false;
  float timestamp = 0.0f;  ///< item 21 as sent (ms or us, per MT / Mt)
  std::uint8_t buttons = 0;
  std::uint8_t joystick_x = 127;
  std::uint8_t joystick_y = 127;
  std::uint8_t tracking_status = 0;  ///< item 40 (0 = lost)
};

/// System status record `2?S` (54 or 55 bytes).
struct Is900StatusEvent {
  char station = '1';
  std::uint16_t flags = 0;   ///< the 3 hex flag characters as a 12-bit value
  bool binary = false;       ///< flags bit 0
  bool centimetres = false;  ///< flags bit 1 (false: inches)
  bool continuous = false;   ///< flags bit 3
  int record_bytes = 0;      ///< 55 or 54
  /// Everything after the flag characters up to (not including) CR LF / LF: BIT error, firmware
  /// version, system id. Not zero-terminated.
  std::array<char, kIs900StatusRecordBytes> text{};
  int text_length = 0;
};

/// Output-list reply `2{n}O` followed by `%2d` codes.
struct Is900OutputListEvent {
  char station = '1';
  std::array<int, kIs900MaxReplyCodes> codes{};
  int code_count = 0;
};

/// Station state reply `21l` followed by flag characters (`1` enabled).
struct Is900StationStateEvent {
  char station = '1';
  std::array<char, kIs900StationStateFlags> flags{};
  int flag_count = 0;
  std::uint32_t enabled_mask = 0;  ///< bit i set when flag character i is `1`
};

/// Timestamp mode reply `31S` followed by 3 hex characters.
struct Is900TimestampModeEvent {
  char station = '1';
  std::uint16_t mode = 0;  ///< the 3 hex characters as a 12-bit value
};

/// Any other `2`/`3` record (or one of the above whose fields do not parse), as text.
struct Is900TextEvent {
  std::uint8_t type = '2';                              ///< `2` or `3`
  std::uint8_t station = '1';                           ///< second byte as received
  std::uint8_t command = 0;                             ///< third byte
  std::array<char, kIs900MaxSystemRecordBytes> text{};  ///< whole record without CR LF / LF
  int text_length = 0;
};

/// Receiver of the parser's events. Every callback runs inside Is900Parser::feed(); the event is
/// valid only for the call. The default implementations ignore the event.
class Is900EventSink {
 public:
  virtual ~Is900EventSink() = default;
  virtual void on_data(const Is900DataEvent& event);
  virtual void on_status(const Is900StatusEvent& event);
  virtual void on_output_list(const Is900OutputListEvent& event);
  virtual void on_station_state(const Is900StationStateEvent& event);
  virtual void on_timestamp_mode(const Is900TimestampModeEvent& event);
  virtual void on_text(const Is900TextEvent& event);
};

// ---------------------------------------------------------------------------------------------
// Parser
// ---------------------------------------------------------------------------------------------

/// Why a candidate record (one starting with `0`, `2` or `3`) was rejected. Each rejection
/// slides the parser forward one byte.
enum class Is900Reject : std::uint8_t {
  bad_station,        ///< second byte is no station character
  bad_terminator,     ///< no CR LF (or space) at an offset where the output list puts one
  bad_value,          ///< a float not finite, an ASCII field that does not parse, a value out of range
  bad_quaternion,     ///< quaternion norm not within the tolerance of 1
  bad_sync_bit,       ///< a 16-bit item's first byte lacks bit 7
  unframed_station,   ///< a station nobody configured, whose record length cannot be found
  bad_system_record,  ///< a `2`/`3` record with a non-printable byte or longer than the cap
  count_,             ///< number of reasons (not a reason)
};
inline constexpr int kIs900RejectReasons = static_cast<int>(Is900Reject::count_);

/// A short static English name of a reason; never null.
const char* describe(Is900Reject reason);

/// Counters of one parser since construction or reset(). At every return from feed():
///   bytes_received == bytes_in_records + bytes_in_unknown_station_records + bytes_skipped
///                     + Is900Parser::buffered()
/// and bytes_skipped >= rejected total, resyncs <= bytes_skipped.
struct Is900Counters {
  std::uint64_t bytes_received = 0;
  std::uint64_t bytes_in_records = 0;  ///< bytes of accepted data and system records
  std::uint64_t bytes_in_unknown_station_records = 0;
  std::uint64_t bytes_skipped = 0;                            ///< bytes slid over while out of sync
  std::uint64_t records_accepted = 0;                         ///< data records decoded and delivered
  std::uint64_t status_records = 0;                           ///< `2`/`3` records delivered (any kind)
  std::uint64_t unknown_station_records = 0;                  ///< data records of unconfigured or unmapped stations
  std::uint64_t resyncs = 0;                                  ///< times the parser lost sync (started sliding)
  std::array<std::uint64_t, kIs900RejectReasons> rejected{};  ///< by Is900Reject

  std::uint64_t rejected_total() const;
  std::uint64_t rejected_for(Is900Reject reason) const { return rejected[static_cast<std::size_t>(reason)]; }
};

/// Streaming parser. Feed it bytes in any chunking; it frames records by the configured output
/// lists and calls the sink for each complete record, in stream order, identically however the
/// bytes are split. Bytes of an incomplete record wait in a fixed internal buffer.
///
/// Framing: at the current position a byte `0` starts a data record (station, status, items,
/// CR LF at the offset the station's list gives; values finite; |q| near 1); `2`/`3` a system
/// record (printable ASCII up to LF, at most kIs900MaxSystemRecordBytes). A candidate that fails
/// is rejected and the parser slides one byte; any other byte is skipped. Nothing beyond the
/// first byte of a failed candidate is discarded.
class Is900Parser {
 public:
  /// Uses the default configuration (binary, cm, no stations) until configure().
  Is900Parser() = default;

  /// Validates and takes config; on failure the previous configuration stays. Buffered bytes and
  /// counters are kept, so the mode or units can change mid-stream.
  [[nodiscard]] Result configure(const Is900Config& config);
  const Is900Config& config() const { return config_; }

  /// Consumes every byte of bytes, delivering events to sink. Never fails, never allocates.
  void feed(std::span<const std::uint8_t> bytes, Is900EventSink& sink);

  /// Drops buffered bytes and zeroes the counters (after a reset or reboot of the box).
  void reset();

  /// Bytes waiting for the rest of their record.
  int buffered() const { return end_ - begin_; }
  const Is900Counters& counters() const { return counters_; }

 private:
  enum class Step : std::uint8_t { need_more, consumed, slid };
  Step step(Is900EventSink& sink);
  Step data_record(int slot, Is900EventSink& sink);
  Step system_record(int slot, Is900EventSink& sink);
  Step reject(Is900Reject reason);
  Step skip_unknown_station(int length);
  void consume(int n, std::uint64_t* counter);
  void deliver_system(int length);
  void slide(Is900Reject* reason);

  Is900Config config_{};
  Is900Counters counters_{};
  std::array<std::uint8_t, 2 * kIs900MaxRecordBytes> buffer_{};
  int begin_ = 0;
  int end_ = 0;
  bool in_sync_ = true;
};

// ---------------------------------------------------------------------------------------------
// Item helpers shared with the encoder
// ---------------------------------------------------------------------------------------------

/// Scales of the 16-bit items: metres, degrees and quaternion units per count of the decoded
/// value.
inline constexpr float kIs900Position16Scale = 3.0f / 32768.0f;
inline constexpr float kIs900Angle16Scale = 180.0f / 32768.0f;
inline constexpr float kIs900Quaternion16Scale = 1.0f / 32768.0f;

/// Decodes one 16-bit value: int16 ((b0 & 0x7F) << 2) | ((b1 & 0x7F) << 9), signed.
constexpr std::int16_t is900_decode16(std::uint8_t b0, std::uint8_t b1) {
  const auto u = static_cast<std::uint16_t>(((b0 & 0x7Fu) << 2) | ((b1 & 0x7Fu) << 9));
  return static_cast<std::int16_t>(u);
}

/// The rotation of IS-900 Euler angles in degrees: R = Rz(yaw) Ry(pitch) Rx(roll).
Quat is900_quat_from_euler_deg(float yaw, float pitch, float roll);

}  // namespace sparsecap::hal
