// What asks the capture daemon to calibrate, besides SIGUSR1 (docs/run.md, "Calibrate on
// demand"):
//   - the VMC protocol's calibration request on a UDP control port: `/VMC/Ext/Set/Calib/Ready`
//     (counted, nothing else), then `/VMC/Ext/Set/Calib/Exec i` (any mode i), as OSC messages or
//     inside OSC bundles. Every other well-formed OSC message is ignored; anything that is not
//     OSC (or is truncated, or longer than the receive buffer) is counted as garbage and dropped;
//   - a key ('c') on an interactive terminal.
// Both are read without blocking from the frame loop into fixed buffers: poll() never allocates
// and reads a bounded number of datagrams or bytes per call, so a flood costs the loop a fixed
// time and the kernel drops the rest. open() allocates (start-up only).
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>

#include <termios.h>

namespace sparsecap::live {

/// What one datagram held.
struct ControlParse {
  int ready = 0;         ///< /VMC/Ext/Set/Calib/Ready messages
  int exec = 0;          ///< /VMC/Ext/Set/Calib/Exec messages with an int argument
  int other = 0;         ///< other well-formed OSC messages (ignored)
  bool garbage = false;  ///< not OSC: nothing of it is used (the counts are then 0)
};

/// Parses one datagram as an OSC message or bundle (nested up to 8 deep). Never allocates.
ControlParse parse_vmc_control(std::span<const std::uint8_t> datagram);

/// Counters of a control port (the daemon's summary).
struct ControlCounters {
  std::uint64_t datagrams = 0;  ///< received
  std::uint64_t ready = 0;
  std::uint64_t exec = 0;     ///< calibration requests received
  std::uint64_t ignored = 0;  ///< well-formed OSC messages of other addresses
  std::uint64_t garbage = 0;  ///< datagrams that were not OSC
};

class ControlPort {
 public:
  /// Largest datagram read whole; a longer one is garbage.
  static constexpr std::size_t kMaxDatagramBytes = 2048;
  /// Datagrams read per poll() at most.
  static constexpr int kMaxDatagramsPerPoll = 32;

  ControlPort() = default;
  ~ControlPort() { close(); }
  ControlPort(const ControlPort&) = delete;
  ControlPort& operator=(const ControlPort&) = delete;

  /// Binds a non-blocking UDP socket to host:port (numeric or resolvable; port 0 picks a free
  /// one, see port()). Returns "" or why it failed (unknown host, port in use, ...).
  std::string open(const std::string& host, int port);
  void close();
  bool is_open() const { return socket_ >= 0; }
  /// The bound port (the one picked for port 0).
  int port() const { return port_; }

  /// Reads the datagrams waiting (at most kMaxDatagramsPerPoll) and returns how many
  /// calibration requests (Exec) they held; 0 when closed. Never blocks or allocates.
  int poll();
  const ControlCounters& counters() const { return counters_; }

 private:
  int socket_ = -1;
  int port_ = 0;
  ControlCounters counters_{};
  std::array<std::uint8_t, kMaxDatagramBytes> buffer_{};
};

/// Keys of an interactive terminal: open() puts stdin in non-canonical mode without echo (the
/// signals of Ctrl-C and Ctrl-\ stay); close() and the destructor restore it. Only while the
/// daemon is the terminal's foreground process group (a background job that touched the
/// terminal would be stopped by SIGTTOU or SIGTTIN). After kill -9, `stty sane` restores it.
class TerminalKeys {
 public:
  TerminalKeys() = default;
  ~TerminalKeys() { close(); }
  TerminalKeys(const TerminalKeys&) = delete;
  TerminalKeys& operator=(const TerminalKeys&) = delete;

  /// true when stdin is a terminal whose foreground the daemon is, and now reads keys; false
  /// (nothing changed) otherwise.
  bool open();
  void close();
  bool is_open() const { return open_; }
  /// Reads the keys typed (at most 64 bytes per call) and returns how many were 'c' or 'C'.
  /// Never blocks or allocates.
  int poll();

 private:
  bool open_ = false;
  termios saved_{};
};

}  // namespace sparsecap::live
