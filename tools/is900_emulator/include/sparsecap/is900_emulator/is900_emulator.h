// An emulator of the InterSense IS-900 serial host protocol (docs/is900-emulator.md; protocol
// facts in ../shared/docs/is900.md): a state machine fed host bytes and time that produces the
// bytes the box would put on the wire. Every byte it emits is written by the encoder of
// sparsecap/hal/is900_encoder.h. No I/O here: pty_link.h carries the bytes to a pseudo-terminal.
//
// Time is seconds since construction, given by the caller and never decreasing. Tracker update
// cycles fall at k / update_rate_hz; cycle k plays frame k of the clip (modulo its length when
// looping). Output is throttled to the simulated link: a byte takes 10 / baud seconds on the
// wire, and bytes released in one advance() call complete within that call's time slice, so
// any window of one second carries at most baud / 10 bytes.
//
// Host-side: allocates, throws std::invalid_argument for bad options or fault lists.
#pragma once

#include <array>
#include <cstdint>
#include <deque>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "sparsecap/core/tracker_sample.h"
#include "sparsecap/hal/is900_protocol.h"
#include "sparsecap/sim/random.h"

namespace sparsecap::emu {

// ---------------------------------------------------------------------------------------------
// Faults
// ---------------------------------------------------------------------------------------------

enum class FaultKind : std::uint8_t {
  split,            ///< output written in random pieces of 1..max bytes with gaps up to gap_ms
  garbage,          ///< with probability p after a data record, 1..max random bytes
  bitflip,          ///< with probability p per data record, one bit of one byte flipped
  unknown_station,  ///< with probability p per cycle, a record of an unconfigured station
  silence,          ///< nothing sent during [at, at + for), repeated every `every` s (0: once)
  reboot,           ///< a reboot (as ^Y) at `at`, repeated every `every` s (0: once)
  lost,             ///< station reports status 0, position frozen, during [at, at + for)
  short_status,     ///< status records of 54 bytes instead of 55
  units_ignored,    ///< `u`/`U` dropped: the first `count` (0: all) from `at` s on, for `for` s (0: no end)
  no_list_reply,    ///< `O{n}` CR queries unanswered (firmware without the reply); `O{n},...` still sets the list
};

/// One fault of a --fault list. Only the fields of its kind are used.
struct FaultSpec {
  FaultKind kind = FaultKind::split;
  double p = 0.05;       ///< garbage, bitflip, unknown_station
  int max_bytes = 7;     ///< split: largest piece; garbage: largest burst
  double gap_ms = 5.0;   ///< split: largest pause between pieces
  double at_s = 5.0;     ///< silence, reboot, lost, units_ignored: first start
  double for_s = 3.0;    ///< silence, lost: duration; units_ignored: duration, 0 for no end
  double every_s = 0.0;  ///< silence, reboot, lost: period (0: once)
  char station = '2';    ///< lost: the station; unknown_station: the ID sent ('7' by default)
  int count = 1;         ///< units_ignored: how many `u`/`U` are dropped (0: every one in the window)
};

/// Parses a fault list: faults separated by commas, each `kind[:key=value]...`, kinds split,
/// garbage, bitflip, unknown, silence, reboot, lost, status54, units, nolist (see
/// docs/is900-emulator.md).
/// An empty list gives no faults. Throws std::invalid_argument naming the offending item.
std::vector<FaultSpec> parse_faults(std::string_view list);
/// The fault written back in the syntax parse_faults reads, every parameter explicit.
std::string format_fault(const FaultSpec& fault);

// ---------------------------------------------------------------------------------------------
// Configuration of the box
// ---------------------------------------------------------------------------------------------

/// What the box is set to: what ^K saves and what it comes back with after a reboot.
struct Is900BoxConfig {
  hal::Is900Format format{};                                                ///< mode (f/F) and units (u/U)
  bool continuous = false;                                                  ///< C / c
  bool timestamp_us = false;                                                ///< Mt (true) / MT (false)
  std::array<hal::Is900OutputList, hal::kIs900MaxStations> output_lists{};  ///< per slot
  std::uint32_t enabled_mask = 0;                                           ///< bit i: station slot i enabled (l{n},1)
};

/// The power-up state of a box never saved: continuous ASCII in inches, every station with a
/// sensor enabled, output list 2,4,1 (position, Euler angles, CR LF) on every station.
Is900BoxConfig factory_config(int station_count);

/// Parses a saved-configuration list (sim-is900 --saved-config, docs/is900-emulator.md): items
/// separated by commas, each a change to base, applied in order: `continuous` / `polled`,
/// `ascii` / `binary`, `inches` / `cm`, `ms` / `us` (timestamp unit), `list=CODES` (every
/// station's output list, codes separated by ':', as `O{n},...` takes them: 2:11:21:40:1),
/// `list{ID}=CODES` (station ID's, 1-9 or A-C, after `list=` if both), `enabled=IDS` (exactly
/// these stations, e.g. `enabled=14`, or `enabled=none`). An empty list gives base. Throws
/// std::invalid_argument naming the offending item: an unknown item, a setting given twice
/// (`polled,continuous` too), an unknown item code or one more than kIs900MaxOutputItems, an
/// empty list, an ID that is no station ID or comes twice.
Is900BoxConfig parse_box_config(std::string_view list, const Is900BoxConfig& base);
/// The configuration in the syntax parse_box_config reads, every setting explicit, a station's
/// list only where it differs from station 1's: parse_box_config turns it back into the same
/// configuration whatever base, when every output list is set (factory_config's are).
std::string format_box_config(const Is900BoxConfig& config);

struct Is900EmulatorOptions {
  int baud = 115200;              ///< link speed; bytes per second = baud / 10
  double update_rate_hz = 120.0;  ///< tracker update cycles per second = frames of the clip per second
  bool loop = true;               ///< false: no data records after the last frame
  double reboot_s = 2.0;          ///< silent time after ^Y (a real box: 15-20 s)
  std::uint64_t seed = 1;         ///< of the fault injection
  std::vector<FaultSpec> faults;
  /// true: the clip starts with the host's first C (continuous output on): cycles before it
  /// play frame 0, and cycle k after it plays frame k - (that cycle). A recording then plays on
  /// its own time line from the moment the host streams, whatever its bring-up took.
  bool start_on_stream = false;
  /// Tracking status item (40) of a tracked sample; 0 is sent for lost ones.
  std::uint8_t tracked_status = 255;
  /// Stations the box has: the first `stations` sensors of the frames become stations 1, 2, ...
  /// (0: one station per sensor). The others are absent: no records, `0` in the `l*` reply.
  int stations = 0;
  /// The IDs of the stations with a sensor, in the frames' sensor order, instead of 1, 2, ...:
  /// "14" makes sensor 0 station 1 and sensor 1 station 4 (sensors plugged into ports 1 and 4;
  /// stations 2 and 3 absent). Records still go out in station order. Empty: `stations` decides.
  std::string station_ids;
  /// The configuration saved in the box (^K) before it was switched on: what it powers up in and
  /// comes back with after a reboot, enables as given (an enabled station without a sensor sends
  /// nothing). Empty: factory_config() with the stations that have a sensor enabled.
  std::optional<Is900BoxConfig> saved_config;
};

/// The sensor of each station slot (-1: no sensor there) that options give frames of
/// sensor_count sensors: options.station_ids, else the first options.stations sensors (0: all)
/// on stations 1, 2, ... Throws std::invalid_argument as the emulator's constructor does for
/// a sensor or station count out of range and for station IDs that are no IS-900 IDs, repeat
/// one, outnumber the sensors or disagree with the station count.
std::array<int, hal::kIs900MaxStations> station_sensors(const Is900EmulatorOptions& options, int sensor_count);

/// What the emulator did since construction.
struct Is900EmulatorStats {
  std::uint64_t bytes_sent = 0;
  std::uint64_t writes = 0;           ///< non-empty advance() outputs
  std::uint64_t cycles = 0;           ///< update cycles that produced records
  std::uint64_t cycles_skipped = 0;   ///< cycles dropped because the link was still busy
  std::uint64_t data_records = 0;     ///< records of real stations (a flipped one included)
  std::uint64_t polled_records = 0;   ///< of those, sent for P
  std::uint64_t system_records = 0;   ///< replies (S, O{n}, l*, MS)
  std::uint64_t encode_failures = 0;  ///< records the encoder refused (value out of its field)
  std::uint64_t garbage_bytes = 0;
  std::uint64_t bit_flips = 0;
  std::uint64_t unknown_station_records = 0;
  std::uint64_t lost_samples = 0;  ///< records sent with tracking status 0
  std::uint64_t reboots = 0;
  std::uint64_t host_bytes = 0;
  std::uint64_t commands = 0;                 ///< commands recognised and executed
  std::uint64_t ignored_commands = 0;         ///< accepted and ignored (alignment, filters, unknown)
  std::uint64_t units_ignored = 0;            ///< `u`/`U` dropped by the units_ignored fault (not in commands)
  std::uint64_t list_queries_unanswered = 0;  ///< `O{n}` queries the no_list_reply fault left unanswered
};

/// The tracker state machine. frames: the clip, one TrackerFrame per update cycle, sensors in
/// order as stations 1, 2, ... (at most kMaxSensors).
class Is900Emulator {
 public:
  /// Throws std::invalid_argument for no frames, a sensor count outside 1..kMaxSensors, a
  /// station count outside 0..sensor count, station IDs that are no IS-900 IDs, repeat one,
  /// outnumber the sensors or disagree with a station count, a baud below 300, a rate or reboot
  /// time not positive.
  Is900Emulator(std::vector<TrackerFrame> frames, Is900EmulatorOptions options);

  /// Host bytes received at now_s (>= every earlier time). Commands take effect at now_s;
  /// replies are queued behind bytes already queued.
  void receive(std::span<const std::uint8_t> bytes, double now_s);
  /// Runs the box until now_s and appends the bytes that left it to out: one write on the
  /// wire (with the split fault, one piece).
  void advance(double now_s, std::vector<std::uint8_t>* out);

  /// Clip played to its end without looping and every queued byte sent.
  bool finished() const;
  /// True while the box reboots (deaf and silent).
  bool rebooting() const { return rebooting_; }
  const Is900BoxConfig& config() const { return config_; }
  const Is900BoxConfig& saved_config() const { return saved_; }
  const Is900EmulatorStats& stats() const { return stats_; }
  const Is900EmulatorOptions& options() const { return options_; }
  /// Stations with a sensor (options.station_ids, options.stations, or every sensor of the frames).
  int station_count() const { return station_count_; }
  /// Emulator time item 21 (timestamps) counts from: the last `MZ`, or the end of the last boot.
  double timestamp_zero_s() const { return timestamp_zero_s_; }
  std::size_t frame_count() const { return frames_.size(); }
  /// The clip frame update cycle k plays (k modulo the length when looping, the last one past
  /// the end otherwise).
  const TrackerFrame& frame_of_cycle(std::uint64_t k) const;
  /// Bytes queued for the wire.
  std::size_t queued() const { return queue_.size(); }

 private:
  void run_until(double t);
  void release(double t);
  void run_cycle(std::uint64_t k, double t, bool polled);
  void queue_record(std::span<const std::uint8_t> bytes, bool data);
  void queue_data_record(int slot, const TrackerFrame& frame, double t, bool polled);
  void command_byte(std::uint8_t c, double t);
  void line_command(double t);
  void start_reboot(double t);
  void reply_status();
  bool window_active(const FaultSpec& f, double t) const;
  bool output_blocked(double t) const;
  bool units_command_dropped(double t) const;
  int cycle_bytes() const;
  const FaultSpec* fault(FaultKind kind) const;

  std::vector<TrackerFrame> frames_;
  Is900EmulatorOptions options_;
  int station_count_ = 0;
  std::uint32_t present_mask_ = 0;                            // bit slot: the station has a sensor
  std::array<int, hal::kIs900MaxStations> sensor_of_slot_{};  // -1: absent
  double bytes_per_s_ = 0.0;
  Is900BoxConfig config_{};
  Is900BoxConfig saved_{};
  Is900EmulatorStats stats_{};
  sim::Random rng_;

  double now_ = 0.0;
  std::uint64_t next_cycle_ = 0;
  std::uint64_t first_cycle_ = 0;  // start_on_stream: the cycle of the host's first C
  bool stream_started_ = false;
  double timestamp_zero_s_ = 0.0;
  bool suspended_ = false;
  bool rebooting_ = false;
  double reboot_end_s_ = 0.0;
  std::vector<double> next_reboot_fault_s_;  // per fault of kind reboot
  std::array<bool, hal::kIs900MaxStations> lost_{};
  std::array<Vec3, hal::kIs900MaxStations> frozen_position_{};

  std::string line_;  // a line command being received
  bool in_line_ = false;

  std::deque<std::uint8_t> queue_;
  std::vector<std::uint8_t> ready_;  // released, not yet returned by advance()
  double wire_free_s_ = 0.0;         // when the wire finishes the last byte released
  double last_release_s_ = 0.0;
  double next_piece_s_ = 0.0;  // split fault: earliest start of the next piece
  int piece_bytes_ = 1;
  bool ended_ = false;  // clip played to its end (no loop)
};

}  // namespace sparsecap::emu
