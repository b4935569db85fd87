// The InterSense IS-900 serial driver (docs/hal.md): a TrackerSource over a SerialTransport that
// brings the box up the robust way of the protocol notes (../shared/docs/is900.md, "What a
// robust driver does"), watches the stream, reconfigures after silence and reconnects after the
// port goes away, all without blocking longer than the caller's timeout and without allocating
// after open().
//
// Bring-up, one step per state, each with a deadline on the Clock:
//   `c` (stop streaming) -> drain for stop_settle_s -> flush input -> `S` (status; 55 or 54 bytes)
//   -> `u`/`U` then `S` again: the status flags must report the units set, else retry
//   -> per mapped station `O{n},<list>\r`, then the query `O{n}\r`; a reply must match (a missing
//      reply is tolerated and counted) -> `f`, `MT\r` (or `Mt\r`), `MZ\r`, `C` -> streaming.
// Watchdog: no data record for watchdog_s while streaming -> the whole bring-up again (the box
// may have rebooted into its saved configuration). Link errors, open failures and abandoned
// bring-ups -> close, wait (backoff doubling from backoff_initial_s to backoff_max_s), reopen.
#pragma once

#include <array>
#include <cstdint>
#include <memory>

#include "sparsecap/hal/is900_frames.h"
#include "sparsecap/hal/is900_protocol.h"
#include "sparsecap/hal/serial_transport.h"
#include "sparsecap/hal/tracker_source.h"

namespace sparsecap::hal {

class RawCaptureWriter;

/// What the host asks of the box and how the parser reads it: which stations feed which
/// sensors, the units, one output list for every station, the timestamp unit. Always binary.
struct Is900LinkConfig {
  StationMap stations{};
  Is900Units units = Is900Units::centimetres;
  Is900OutputList output_list = Is900OutputList::recommended();
  bool timestamp_us = false;  ///< `Mt` (microseconds) instead of `MT` (milliseconds)

  /// The parser configuration: binary, the units, each mapped station with the list and its
  /// sensor. invalid_argument for an empty station map or a list the parser refuses.
  [[nodiscard]] Result parser_config(Is900Config* out) const;
};

/// Settings of the serial driver. Times in seconds on the driver's Clock.
struct Is900SerialSourceConfig {
  SerialSettings serial{};  ///< path and baud (default 115200)
  Is900LinkConfig link{};
  double stop_settle_s = 0.25;      ///< after `c`: bytes still arriving are drained this long
  double reply_timeout_s = 1.0;     ///< wait for a status reply
  int status_attempts = 3;          ///< `S` sent this often before the bring-up is abandoned
  int units_attempts = 3;           ///< `u` + `S` rounds before the bring-up is abandoned
  bool verify_output_lists = true;  ///< query `O{n}` after setting it
  double list_reply_timeout_s = 0.3;
  double watchdog_s = 2.0;         ///< no data record this long while streaming -> reconfigure
  double backoff_initial_s = 0.5;  ///< first wait before reopening
  double backoff_max_s = 8.0;
  /// Optional raw capture of every byte with host receive times (is900_capture.h); not owned,
  /// must be open before start() and outlive the source. Write errors stop capturing and count
  /// capture_errors; they never stop the driver.
  RawCaptureWriter* capture = nullptr;

  /// invalid_argument for invalid serial settings or link, a non-positive time or attempt count,
  /// or backoff_max_s < backoff_initial_s.
  [[nodiscard]] Result validate() const;
};

/// The IS-900 serial source. The transport and the clock are the caller's and must outlive it.
class Is900SerialSource final : public TrackerSource, private Is900EventSink {
 public:
  Is900SerialSource(const Is900SerialSourceConfig& config, SerialTransport& transport, Clock& clock);
  ~Is900SerialSource() override;

  /// Where the bring-up is (finer than state()); for tests and diagnostics.
  enum class Step : std::uint8_t {
    idle,
    wait_reconnect,  ///< disconnected; next open at the retry time
    stop_settle,     ///< `c` sent, draining
    status_wait,     ///< first `S` sent
    units_wait,      ///< units and second `S` sent
    list_wait,       ///< `O{n}` query sent
    streaming,
  };
  Step step() const { return step_; }
  /// Seconds the next reopen waits after a failure.
  double backoff_s() const { return backoff_s_; }
  const Is900Parser& parser() const { return parser_; }

 protected:
  Result _open(int* out_sensor_count) override;
  Result _start() override;
  Result _read_frame(double timeout_s, SourceFrame* out) override;
  void _close() override;

 private:
  // Parser events: data records go to the frame assembler at once; replies wait for after_feed.
  void on_data(const Is900DataEvent& event) override;
  void on_status(const Is900StatusEvent& event) override;
  void on_output_list(const Is900OutputListEvent& event) override;
  void on_station_state(const Is900StationStateEvent& event) override;
  void on_timestamp_mode(const Is900TimestampModeEvent& event) override;
  void on_text(const Is900TextEvent& event) override;

  void try_connect(double now);
  void begin_bringup(double now);
  void lose_link(double now, const char* why);
  void abandon_bringup(double now, const char* why);
  void on_step_deadline(double now);
  void after_feed(double now);
  void send_station_list(double now);
  void next_station(double now);
  void enter_streaming(double now);
  void reset_parser(double now);
  bool send(const char* text);
  void capture(std::uint8_t kind, double t, std::span<const std::uint8_t> bytes);

  Is900SerialSourceConfig config_;
  SerialTransport& transport_;
  Clock& clock_;
  Is900Parser parser_{};
  Is900ParserTally tally_{};
  Is900FrameAssembler assembler_{};
  Is900Config parser_config_{};
  FrameQueue queue_{};

  Step step_ = Step::idle;
  double step_deadline_ = 0.0;
  double retry_at_ = 0.0;
  double backoff_s_ = 0.5;
  int attempts_ = 0;  ///< of the current step
  int station_ = 0;   ///< sensor whose list is being set
  bool list_retried_ = false;
  bool link_lost_ = false;  ///< a loss happened since the last time streaming began
  bool send_failed_ = false;
  bool capturing_ = false;
  double feed_time_ = 0.0;  ///< host receive time of the bytes being fed
  bool status_pending_ = false;
  Is900StatusEvent status_{};
  bool list_pending_ = false;
  Is900OutputListEvent list_reply_{};
  std::array<std::uint8_t, 512> rx_{};
};

/// Monado-style entry point: a heap-allocated serial source (allocates here, never later).
std::unique_ptr<TrackerSource> is900_serial_source_create(const Is900SerialSourceConfig& config,
                                                          SerialTransport& transport, Clock& clock);

}  // namespace sparsecap::hal
