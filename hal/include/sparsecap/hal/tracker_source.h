// The tracker source interface the live daemon reads (docs/hal.md): one abstract TrackerSource,
// one small backend per device (the IS-900 serial driver in hal/is900/, replays in hal/is900/ and
// hal/replay/, a fake in hal/fake/), picked by the caller. ArduPilot AP_HAL style: the public
// methods are non-virtual, hold the invariants (call order, argument checks, statistics,
// sequence numbers) and call the protected virtual _open/_start/_read_frame/_close hooks.
//
// Results, never exceptions; a backend may allocate in its constructor or open(), never after.
#pragma once

#include <array>
#include <cstdint>
#include <span>

#include "sparsecap/core/limits.h"
#include "sparsecap/core/result.h"
#include "sparsecap/core/tracker_sample.h"

namespace sparsecap::hal {

// ---------------------------------------------------------------------------------------------
// Time
// ---------------------------------------------------------------------------------------------

/// Monotonic time in seconds, and a way to wait. Sources take one so tests run on a manual clock.
class Clock {
 public:
  virtual ~Clock() = default;
  /// Monotonic seconds since an arbitrary origin.
  virtual double now_s() const = 0;
  /// Returns at the earliest when now_s() >= t (at once when t has passed).
  virtual void sleep_until(double t) = 0;
};

/// std::chrono::steady_clock (CLOCK_MONOTONIC on Linux).
class SteadyClock final : public Clock {
 public:
  double now_s() const override;
  void sleep_until(double t) override;
};

/// A clock that only moves when told: sleep_until jumps to t, advance() adds. Deterministic tests.
class ManualClock final : public Clock {
 public:
  explicit ManualClock(double start_s = 0.0) : now_(start_s) {}
  double now_s() const override { return now_; }
  void sleep_until(double t) override {
    if (t > now_) now_ = t;
  }
  void advance(double dt) {
    if (dt > 0) now_ += dt;
  }

 private:
  double now_;
};

// ---------------------------------------------------------------------------------------------
// Station to sensor map
// ---------------------------------------------------------------------------------------------

/// Which tracker station feeds which sensor of the set: sensor i is fed by station(i). The
/// caller gives it (e.g. station '1' = pelvis = sensor 0); IDs need not be contiguous.
class StationMap {
 public:
  /// Sets the stations of sensors 0..n-1. invalid_argument (map unchanged) for an ID that is no
  /// IS-900 station character (`1`-`9`, `A`-`C`, lower case accepted and stored upper case) or
  /// appears twice, or an empty list; capacity_exceeded beyond kMaxSensors.
  [[nodiscard]] Result set(std::span<const char> stations);
  int sensor_count() const { return count_; }
  /// Station character of sensor i (canonical upper case); 0 when i is out of range.
  char station(int sensor) const { return sensor >= 0 && sensor < count_ ? ids_[static_cast<std::size_t>(sensor)] : 0; }
  /// Sensor fed by station id, or -1.
  int sensor_of(char id) const;

 private:
  std::array<char, kMaxSensors> ids_{};
  int count_ = 0;
};

// ---------------------------------------------------------------------------------------------
// Frames, state, statistics
// ---------------------------------------------------------------------------------------------

/// One complete set of station samples. frame.time_s is the host receive time (monotonic
/// seconds, the source's Clock) of the bytes completing the frame; frame.samples are in sensor
/// order with per-sensor tracked flags. A sensor without a record in this frame holds its last
/// reading with tracked = false and updated = false.
struct SourceFrame {
  TrackerFrame frame{};
  /// Device timestamp in seconds of the record completing the frame (IS-900 item 21), when the
  /// device sends one; float32 on the wire, so it loses precision after hours: prefer time_s.
  double device_time_s = 0.0;
  bool has_device_time = false;
  /// Number of this frame among those the source completed since open (0-based). Gaps mean
  /// frames completed but superseded before read_frame returned them.
  std::uint64_t sequence = 0;
  /// True for sensors that received a record in this frame.
  std::array<bool, kMaxSensors> updated{};
};

/// Where a source is. Serial: idle -> (connect) configuring -> streaming; loss of the port ->
/// disconnected (reconnect with backoff) -> configuring; watchdog -> configuring.
enum class SourceState : std::uint8_t {
  closed,        ///< not open (construction, after close())
  idle,          ///< open, not started
  disconnected,  ///< started, no device link; retrying with backoff
  configuring,   ///< link up, bring-up (stop, status, units, output lists, mode) in progress
  streaming,     ///< records arriving, frames delivered
  finished,      ///< a replay reached its end; read_frame returns no_data
};

/// A short static English name of a state; never null.
const char* describe(SourceState state);

/// Statistics since open(). Backends fill the fields that apply; the rest stay 0.
struct SourceStats {
  std::uint64_t bytes_received = 0;   ///< bytes read from the link (or the capture)
  std::uint64_t bytes_sent = 0;       ///< command bytes written
  std::uint64_t bytes_discarded = 0;  ///< bytes read while draining after `c` (not parsed)
  std::uint64_t records = 0;          ///< data records decoded
  std::uint64_t system_records = 0;   ///< `2`/`3` records decoded
  std::uint64_t rejected = 0;         ///< parser rejections (all reasons)
  std::uint64_t resyncs = 0;          ///< times the parser lost sync
  std::uint64_t frames_completed = 0;
  std::uint64_t frames_incomplete = 0;        ///< completed with at least one sensor missing
  std::uint64_t frames_delivered = 0;         ///< returned by read_frame
  std::uint64_t frames_superseded = 0;        ///< completed, never returned (a newer one was)
  std::uint64_t read_timeouts = 0;            ///< read_frame calls that returned timeout
  std::uint64_t bringups = 0;                 ///< bring-up sequences started
  std::uint64_t bringup_failures = 0;         ///< bring-ups abandoned (no status, units, list)
  std::uint64_t units_mismatches = 0;         ///< status records reporting other units than set
  std::uint64_t output_list_mismatches = 0;   ///< `O{n}` replies differing from the list set
  std::uint64_t output_lists_unverified = 0;  ///< `O{n}` queries without a reply (tolerated)
  std::uint64_t watchdog_resets = 0;          ///< no record for the watchdog period while streaming
  std::uint64_t open_attempts = 0;            ///< transport opens tried
  std::uint64_t open_failures = 0;
  std::uint64_t link_losses = 0;     ///< read/write errors that closed the link
  std::uint64_t reconnects = 0;      ///< streaming again after a link loss
  std::uint64_t capture_errors = 0;  ///< raw capture writes that failed (capture stops)
  double last_record_time_s = 0.0;   ///< host time of the newest data record
};

// ---------------------------------------------------------------------------------------------
// The interface
// ---------------------------------------------------------------------------------------------

/// A source of tracker frames. Call order: open() -> start() -> read_frame()... -> close();
/// close() is allowed in any state, open() again after it. Not thread-safe: one thread drives it.
class TrackerSource {
 public:
  virtual ~TrackerSource() = default;
  TrackerSource() = default;
  TrackerSource(const TrackerSource&) = delete;
  TrackerSource& operator=(const TrackerSource&) = delete;

  /// Validates the configuration and acquires what the backend needs (files, buffers); the only
  /// place a backend allocates. Statistics are zeroed. invalid_argument when not closed or the
  /// configuration is invalid; backend errors (io_error, ...) leave the source closed.
  [[nodiscard]] Result open();
  /// Starts acquisition (serial: the first connection attempt happens in the next read_frame).
  /// invalid_argument unless idle.
  [[nodiscard]] Result start();
  /// Drives the source for at most timeout_s seconds (0 = only what is already there) and writes
  /// the newest frame completed since the previous call into *out. ok with a frame; timeout when
  /// none completed in time (the serial driver keeps reconnecting and reconfiguring meanwhile);
  /// no_data when a replay has ended (state finished); invalid_argument when not started, out is
  /// null or timeout_s is negative or not finite. Never allocates.
  [[nodiscard]] Result read_frame(double timeout_s, SourceFrame* out);
  /// Stops and releases everything; state closed. Statistics stay readable until open().
  void close();

  SourceState state() const { return state_; }
  const SourceStats& stats() const { return stats_; }
  /// Sensors of every frame (set by open()).
  int sensor_count() const { return sensor_count_; }
  /// Why the last failure happened (a bring-up step, a transport error): a static string, "" when
  /// none. Informational; the state and the statistics are the contract.
  const char* last_error() const { return last_error_; }

 protected:
  /// Backend hooks. _open returns the sensor count through out_sensor_count (1..kMaxSensors).
  virtual Result _open(int* out_sensor_count) = 0;
  virtual Result _start() = 0;
  /// Same contract as read_frame, with a validated deadline on the source's clock; on ok the
  /// frame's sequence is the backend's (frames_completed - 1 at completion).
  virtual Result _read_frame(double timeout_s, SourceFrame* out) = 0;
  virtual void _close() = 0;

  void set_state(SourceState s) { state_ = s; }
  SourceStats& mutable_stats() { return stats_; }
  void set_last_error(const char* text) { last_error_ = text != nullptr ? text : ""; }

 private:
  SourceState state_ = SourceState::closed;
  SourceStats stats_{};
  int sensor_count_ = 0;
  const char* last_error_ = "";
};

// ---------------------------------------------------------------------------------------------
// Completed-frame queue (shared by backends)
// ---------------------------------------------------------------------------------------------

/// Fixed ring of completed frames. push() drops the oldest when full (counted by the caller via
/// the return value); a live source takes the newest, a replay the oldest.
class FrameQueue {
 public:
  static constexpr int kCapacity = 16;
  /// Appends; returns true when the oldest frame had to be dropped to make room.
  bool push(const SourceFrame& frame);
  /// Moves the oldest frame to *out; false when empty.
  bool pop_oldest(SourceFrame* out);
  /// Moves the newest frame to *out and drops the rest; returns how many were dropped, -1 when
  /// empty.
  int take_newest(SourceFrame* out);
  int size() const { return count_; }
  void clear() {
    count_ = 0;
    head_ = 0;
  }

 private:
  std::array<SourceFrame, kCapacity> frames_{};
  int head_ = 0;  ///< index of the oldest
  int count_ = 0;
};

}  // namespace sparsecap::hal
