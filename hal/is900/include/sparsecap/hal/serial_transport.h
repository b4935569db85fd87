// The byte link under the IS-900 driver (docs/hal.md, "Transport"): a tiny interface so the
// bring-up state machine runs against a scripted fake in tests, and two implementations:
//   - LibSerialPortTransport: libserialport, for serial ports and USB adapters (the product);
//   - PosixTtyTransport: termios on the device node, for pseudo-terminals (emulators, tests),
//     which libserialport 0.1.1 refuses (its port lookup needs a /sys/class/tty symlink and its
//     open fails with ENOTTY on the modem-line ioctl).
// Both set raw 8N1 with no flow control: never XON/XOFF (^S and ^Q are tracker commands), no
// RTS/CTS. Nothing here allocates after open() (libserialport allocates its port record at the
// first successful open and keeps it until close()).
#pragma once

#include <array>
#include <cstdint>
#include <span>
#include <string_view>

#include "sparsecap/core/result.h"

struct sp_port;

namespace sparsecap::hal {

/// Longest device path, without the terminating zero.
inline constexpr int kMaxDevicePathLength = 255;

/// A file or device path stored in place (no allocation), zero-terminated.
struct FixedPath {
  std::array<char, kMaxDevicePathLength + 1> chars{};

  /// invalid_argument (path unchanged) when p is empty, longer than kMaxDevicePathLength or
  /// contains a zero byte.
  [[nodiscard]] Result set(std::string_view p);
  const char* c_str() const { return chars.data(); }
  bool empty() const { return chars[0] == 0; }
  bool operator==(const FixedPath&) const = default;
};

/// Which device and how fast. Always 8 data bits, no parity, 1 stop bit, no flow control.
struct SerialSettings {
  FixedPath path{};
  int baud = 115200;

  /// path.set(p).
  [[nodiscard]] Result set_path(std::string_view p) { return path.set(p); }
  /// invalid_argument when the path is empty or baud is not one of 9600, 19200, 38400, 57600,
  /// 115200.
  [[nodiscard]] Result validate() const;
};

/// A bidirectional byte link.
class SerialTransport {
 public:
  virtual ~SerialTransport() = default;
  /// Opens and configures the link. io_error when the device is missing or refuses the
  /// settings (the link stays closed); invalid_argument for bad settings.
  [[nodiscard]] virtual Result open(const SerialSettings& settings) = 0;
  /// Closes; harmless when closed.
  virtual void close() = 0;
  virtual bool is_open() const = 0;
  /// Waits up to timeout_s (0: no wait) for bytes and reads those available, at most out.size().
  /// ok with *out_count > 0; timeout with *out_count == 0; io_error when the link is gone (read
  /// error, hang-up, the device path vanished): the caller closes and reopens.
  [[nodiscard]] virtual Result read(std::span<std::uint8_t> out, double timeout_s, int* out_count) = 0;
  /// Writes every byte (waiting briefly for room). io_error when that fails.
  [[nodiscard]] virtual Result write(std::span<const std::uint8_t> bytes) = 0;
  /// Discards bytes received but not yet read. io_error when that fails.
  [[nodiscard]] virtual Result flush_input() = 0;
};

/// libserialport. open() looks the port up (once; the record is reused by reopens), opens it
/// read-write and sets the baud rate, 8N1 and SP_FLOWCONTROL_NONE. A read that times out also
/// checks that the device path still exists, so an unplugged USB adapter is noticed even when
/// the kernel reports no error.
class LibSerialPortTransport final : public SerialTransport {
 public:
  LibSerialPortTransport() = default;
  ~LibSerialPortTransport() override;
  LibSerialPortTransport(const LibSerialPortTransport&) = delete;
  LibSerialPortTransport& operator=(const LibSerialPortTransport&) = delete;

  Result open(const SerialSettings& settings) override;
  void close() override;
  bool is_open() const override { return open_; }
  Result read(std::span<std::uint8_t> out, double timeout_s, int* out_count) override;
  Result write(std::span<const std::uint8_t> bytes) override;
  Result flush_input() override;

 private:
  void release_port();
  sp_port* port_ = nullptr;
  FixedPath looked_up_{};  ///< path port_ was looked up for
  bool open_ = false;
};

/// termios on the device node (O_NOCTTY, raw, 8N1, CLOCAL, no IXON/IXOFF/CRTSCTS, VMIN = VTIME
/// = 0, poll() for waiting). A hang-up (the pty master closed, the device unplugged) is io_error.
class PosixTtyTransport final : public SerialTransport {
 public:
  PosixTtyTransport() = default;
  ~PosixTtyTransport() override;
  PosixTtyTransport(const PosixTtyTransport&) = delete;
  PosixTtyTransport& operator=(const PosixTtyTransport&) = delete;

  Result open(const SerialSettings& settings) override;
  void close() override;
  bool is_open() const override { return fd_ >= 0; }
  Result read(std::span<std::uint8_t> out, double timeout_s, int* out_count) override;
  Result write(std::span<const std::uint8_t> bytes) override;
  Result flush_input() override;

 private:
  int fd_ = -1;
};

}  // namespace sparsecap::hal
