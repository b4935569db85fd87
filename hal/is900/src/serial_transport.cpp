#include "sparsecap/hal/serial_transport.h"

#include <fcntl.h>
#include <libserialport.h>
#include <poll.h>
#include <sys/stat.h>
#include <termios.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstring>

namespace sparsecap::hal {

namespace {

/// Milliseconds of a timeout, rounded up so a positive timeout never becomes 0.
int timeout_ms(double timeout_s) {
  if (!(timeout_s > 0)) return 0;
  const double ms = std::ceil(timeout_s * 1000.0);
  return ms > 1e9 ? 1000000000 : static_cast<int>(ms);
}

/// How long write() waits for room in the output buffer before it reports io_error.
constexpr int kWriteTimeoutMs = 500;

bool path_exists(const char* path) {
  struct stat st {};
  return ::stat(path, &st) == 0;
}

}  // namespace

Result FixedPath::set(std::string_view p) {
  if (p.empty() || p.size() > static_cast<std::size_t>(kMaxDevicePathLength)) return Result::invalid_argument;
  if (p.find('\0') != std::string_view::npos) return Result::invalid_argument;
  chars.fill(0);
  std::memcpy(chars.data(), p.data(), p.size());
  return Result::ok;
}

Result SerialSettings::validate() const {
  if (path.empty() || path.chars.back() != 0) return Result::invalid_argument;
  switch (baud) {
    case 9600:
    case 19200:
    case 38400:
    case 57600:
    case 115200: return Result::ok;
    default: return Result::invalid_argument;
  }
}

// ---------------------------------------------------------------------------------------------
// libserialport
// ---------------------------------------------------------------------------------------------

LibSerialPortTransport::~LibSerialPortTransport() {
  close();
  release_port();
}

void LibSerialPortTransport::release_port() {
  if (port_ != nullptr) sp_free_port(port_);
  port_ = nullptr;
  looked_up_ = FixedPath{};
}

Result LibSerialPortTransport::open(const SerialSettings& settings) {
  if (failed(settings.validate())) return Result::invalid_argument;
  close();
  if (port_ != nullptr && !(looked_up_ == settings.path)) release_port();
  if (port_ == nullptr) {
    if (sp_get_port_by_name(settings.path.c_str(), &port_) != SP_OK) {
      port_ = nullptr;
      return Result::io_error;
    }
    looked_up_ = settings.path;
  }
  if (sp_open(port_, SP_MODE_READ_WRITE) != SP_OK) return Result::io_error;
  open_ = true;
  if (sp_set_baudrate(port_, settings.baud) != SP_OK || sp_set_bits(port_, 8) != SP_OK ||
      sp_set_parity(port_, SP_PARITY_NONE) != SP_OK || sp_set_stopbits(port_, 1) != SP_OK ||
      sp_set_flowcontrol(port_, SP_FLOWCONTROL_NONE) != SP_OK) {
    close();
    return Result::io_error;
  }
  return Result::ok;
}

void LibSerialPortTransport::close() {
  if (open_ && port_ != nullptr) sp_close(port_);
  open_ = false;
}

Result LibSerialPortTransport::read(std::span<std::uint8_t> out, double timeout_s, int* out_count) {
  *out_count = 0;
  if (!open_ || out.empty()) return Result::io_error;
  const int ms = timeout_ms(timeout_s);
  // sp_blocking_read_next with 0 ms waits forever, so a zero timeout is a non-blocking read.
  const sp_return r = ms == 0 ? sp_nonblocking_read(port_, out.data(), out.size())
                              : sp_blocking_read_next(port_, out.data(), out.size(), static_cast<unsigned>(ms));
  if (r < 0) return Result::io_error;
  if (r == 0) {
    if (!path_exists(looked_up_.c_str())) return Result::io_error;
    return Result::timeout;
  }
  *out_count = static_cast<int>(r);
  return Result::ok;
}

Result LibSerialPortTransport::write(std::span<const std::uint8_t> bytes) {
  if (!open_) return Result::io_error;
  if (bytes.empty()) return Result::ok;
  const sp_return r = sp_blocking_write(port_, bytes.data(), bytes.size(), kWriteTimeoutMs);
  return r == static_cast<sp_return>(bytes.size()) ? Result::ok : Result::io_error;
}

Result LibSerialPortTransport::flush_input() {
  if (!open_) return Result::io_error;
  return sp_flush(port_, SP_BUF_INPUT) == SP_OK ? Result::ok : Result::io_error;
}

// ---------------------------------------------------------------------------------------------
// termios
// ---------------------------------------------------------------------------------------------

namespace {

speed_t termios_speed(int baud) {
  switch (baud) {
    case 9600: return B9600;
    case 19200: return B19200;
    case 38400: return B38400;
    case 57600: return B57600;
    default: return B115200;
  }
}

}  // namespace

PosixTtyTransport::~PosixTtyTransport() { close(); }

Result PosixTtyTransport::open(const SerialSettings& settings) {
  if (failed(settings.validate())) return Result::invalid_argument;
  close();
  const int fd = ::open(settings.path.c_str(), O_RDWR | O_NOCTTY | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) return Result::io_error;
  termios tio{};
  if (::tcgetattr(fd, &tio) != 0) {
    ::close(fd);
    return Result::io_error;
  }
  ::cfmakeraw(&tio);  // no echo, no canonical mode, no CR/LF translation, 8 bits, no parity
  tio.c_cflag &= static_cast<tcflag_t>(~(CSTOPB | PARENB | CRTSCTS | CSIZE));
  tio.c_cflag |= CS8 | CLOCAL | CREAD;
  tio.c_iflag &= static_cast<tcflag_t>(~(IXON | IXOFF | IXANY));
  tio.c_cc[VMIN] = 0;
  tio.c_cc[VTIME] = 0;
  const speed_t speed = termios_speed(settings.baud);
  if (::cfsetispeed(&tio, speed) != 0 || ::cfsetospeed(&tio, speed) != 0 || ::tcsetattr(fd, TCSANOW, &tio) != 0) {
    ::close(fd);
    return Result::io_error;
  }
  fd_ = fd;
  return Result::ok;
}

void PosixTtyTransport::close() {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
}

Result PosixTtyTransport::read(std::span<std::uint8_t> out, double timeout_s, int* out_count) {
  *out_count = 0;
  if (fd_ < 0 || out.empty()) return Result::io_error;
  pollfd pfd{fd_, POLLIN, 0};
  const int n = ::poll(&pfd, 1, timeout_ms(timeout_s));
  if (n < 0) return errno == EINTR ? Result::timeout : Result::io_error;
  if (n == 0) return Result::timeout;
  if ((pfd.revents & POLLIN) == 0) return Result::io_error;  // POLLHUP, POLLERR, POLLNVAL only
  const ssize_t got = ::read(fd_, out.data(), out.size());
  if (got > 0) {
    *out_count = static_cast<int>(got);
    return Result::ok;
  }
  if (got < 0 && (errno == EAGAIN || errno == EINTR)) return Result::timeout;
  return Result::io_error;  // 0 bytes after POLLIN: end of file; < 0: EIO after a hang-up
}

Result PosixTtyTransport::write(std::span<const std::uint8_t> bytes) {
  if (fd_ < 0) return Result::io_error;
  std::size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::write(fd_, bytes.data() + done, bytes.size() - done);
    if (n > 0) {
      done += static_cast<std::size_t>(n);
      continue;
    }
    if (n < 0 && errno == EINTR) continue;
    if (n < 0 && errno == EAGAIN) {
      pollfd pfd{fd_, POLLOUT, 0};
      if (::poll(&pfd, 1, kWriteTimeoutMs) <= 0 || (pfd.revents & POLLOUT) == 0) return Result::io_error;
      continue;
    }
    return Result::io_error;
  }
  return Result::ok;
}

Result PosixTtyTransport::flush_input() {
  if (fd_ < 0) return Result::io_error;
  return ::tcflush(fd_, TCIFLUSH) == 0 ? Result::ok : Result::io_error;
}

}  // namespace sparsecap::hal
