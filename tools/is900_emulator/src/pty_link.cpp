// The pty of the IS-900 emulator and its real-time loop (pty_link.h).
#include "sparsecap/is900_emulator/pty_link.h"

#include <cerrno>
#include <chrono>
#include <cstring>
#include <stdexcept>
#include <system_error>
#include <vector>

#include <fcntl.h>
#include <poll.h>
#include <stdlib.h>
#include <sys/ioctl.h>
#include <termios.h>
#include <unistd.h>

namespace sparsecap::emu {
namespace {

[[noreturn]] void fail_errno(const std::string& what) { throw std::runtime_error(what + ": " + std::strerror(errno)); }

}  // namespace

PtyLink::PtyLink(std::filesystem::path link_path) : link_(std::move(link_path)) {
  master_ = posix_openpt(O_RDWR | O_NOCTTY);
  if (master_ < 0) fail_errno("posix_openpt");
  try {
    if (grantpt(master_) != 0) fail_errno("grantpt");
    if (unlockpt(master_) != 0) fail_errno("unlockpt");
    std::array<char, 128> name{};
    if (ptsname_r(master_, name.data(), name.size()) != 0) fail_errno("ptsname_r");
    slave_name_ = name.data();
    slave_ = ::open(slave_name_.c_str(), O_RDWR | O_NOCTTY);
    if (slave_ < 0) fail_errno("open " + slave_name_);
    termios tio{};
    if (tcgetattr(slave_, &tio) != 0) fail_errno("tcgetattr " + slave_name_);
    cfmakeraw(&tio);  // 8N1, no echo, no CR/LF translation, no XON/XOFF (^S/^Q are commands)
    tio.c_cflag |= CLOCAL | CREAD;
    cfsetispeed(&tio, B115200);
    cfsetospeed(&tio, B115200);
    if (tcsetattr(slave_, TCSANOW, &tio) != 0) fail_errno("tcsetattr " + slave_name_);
    const int flags = fcntl(master_, F_GETFL);
    if (flags < 0 || fcntl(master_, F_SETFL, flags | O_NONBLOCK) != 0) fail_errno("fcntl O_NONBLOCK");
    std::error_code ec;
    const auto status = std::filesystem::symlink_status(link_, ec);
    if (std::filesystem::is_symlink(status)) {
      std::filesystem::remove(link_, ec);
    } else if (std::filesystem::exists(status)) {
      throw std::runtime_error(link_.string() + " exists and is not a symlink; not replacing it");
    }
    std::filesystem::create_symlink(slave_name_, link_, ec);
    if (ec) throw std::runtime_error("symlink " + link_.string() + " -> " + slave_name_ + ": " + ec.message());
  } catch (...) {
    if (slave_ >= 0) ::close(slave_);
    ::close(master_);
    throw;
  }
}

PtyLink::~PtyLink() {
  std::error_code ec;
  if (std::filesystem::is_symlink(std::filesystem::symlink_status(link_, ec)) &&
      std::filesystem::read_symlink(link_, ec) == slave_name_) {
    std::filesystem::remove(link_, ec);
  }
  ::close(slave_);
  ::close(master_);
}

int PtyLink::unread_bytes() const {
  int n = 0;
  return ioctl(slave_, FIONREAD, &n) == 0 ? n : 0;
}

void PtyLink::drop_unread() { (void)tcflush(slave_, TCIFLUSH); }

void pump_emulator(Is900Emulator& emulator, PtyLink& link, double now_s, const LoopOptions& options, LoopStats* stats) {
  std::array<std::uint8_t, 512> in{};
  for (;;) {
    const ssize_t n = ::read(link.master_fd(), in.data(), in.size());
    if (n < 0 && errno != EAGAIN && errno != EINTR && errno != EIO) fail_errno("read pty");
    if (n <= 0) break;
    stats->bytes_read += static_cast<std::uint64_t>(n);
    emulator.receive({in.data(), static_cast<std::size_t>(n)}, now_s);
  }
  std::vector<std::uint8_t> out;
  emulator.advance(now_s, &out);
  if (out.empty()) return;
  if (link.unread_bytes() > options.max_unread_bytes) {
    stats->bytes_dropped += static_cast<std::uint64_t>(link.unread_bytes());
    link.drop_unread();
  }
  const ssize_t n = ::write(link.master_fd(), out.data(), out.size());
  if (n < 0 && errno != EAGAIN && errno != EINTR && errno != EIO) fail_errno("write pty");
  const std::size_t written = n > 0 ? static_cast<std::size_t>(n) : 0;
  stats->bytes_written += written;
  stats->bytes_dropped += out.size() - written;
}

LoopStats run_emulator_loop(Is900Emulator& emulator, PtyLink& link, const std::atomic<bool>& stop,
                            const LoopOptions& options) {
  using Clock = std::chrono::steady_clock;
  const Clock::time_point start = Clock::now();
  const auto now_s = [&] { return std::chrono::duration<double>(Clock::now() - start).count(); };
  const int timeout_ms = std::max(1, static_cast<int>(options.tick_s * 1000.0 + 0.5));
  LoopStats stats;
  while (!stop.load() && !emulator.finished()) {
    pollfd p{link.master_fd(), POLLIN, 0};
    if (::poll(&p, 1, timeout_ms) < 0 && errno != EINTR) fail_errno("poll");
    pump_emulator(emulator, link, now_s(), options, &stats);
  }
  return stats;
}

}  // namespace sparsecap::emu
