#include "sparsecap/live/control_input.h"

#include <cerrno>
#include <cstring>
#include <string_view>

#include <netdb.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

namespace sparsecap::live {
namespace {

constexpr std::string_view kReady = "/VMC/Ext/Set/Calib/Ready";
constexpr std::string_view kExec = "/VMC/Ext/Set/Calib/Exec";
constexpr int kMaxBundleDepth = 8;

/// True when stdin is the controlling terminal and another process group is its foreground
/// (the daemon runs as a background job). A terminal that is not the controlling one sends no
/// SIGTTOU or SIGTTIN (tcgetpgrp fails on it).
bool in_background() {
  const pid_t foreground = ::tcgetpgrp(0);
  return foreground >= 0 && foreground != ::getpgrp();
}

/// An OSC string at at: NUL-terminated within data, padded to 4 bytes. Returns the bytes it
/// takes (a multiple of 4), 0 when malformed.
std::size_t osc_string(std::span<const std::uint8_t> data, std::size_t at, std::string_view* out) {
  if (at >= data.size()) return 0;
  const auto* begin = reinterpret_cast<const char*>(data.data() + at);
  const void* nul = std::memchr(begin, 0, data.size() - at);
  if (nul == nullptr) return 0;
  const std::size_t length = static_cast<std::size_t>(static_cast<const char*>(nul) - begin);
  const std::size_t padded = (length + 4) & ~std::size_t{3};
  if (padded > data.size() - at) return 0;
  *out = std::string_view(begin, length);
  return padded;
}

std::int32_t big_endian_i32(const std::uint8_t* p) {
  return static_cast<std::int32_t>((std::uint32_t{p[0]} << 24) | (std::uint32_t{p[1]} << 16) |
                                   (std::uint32_t{p[2]} << 8) | std::uint32_t{p[3]});
}

/// One OSC message; false when malformed.
bool parse_message(std::span<const std::uint8_t> data, ControlParse* out) {
  std::string_view address, tags;
  const std::size_t a = osc_string(data, 0, &address);
  if (a == 0 || address.empty() || address.front() != '/') return false;
  if (a == data.size()) {  // no type tag string: an old-style message without arguments
    tags = ",";
  } else {
    const std::size_t t = osc_string(data, a, &tags);
    if (t == 0 || tags.empty() || tags.front() != ',') return false;
  }
  if (address == kReady) {
    ++out->ready;
  } else if (address == kExec) {
    // The first argument must be the int mode.
    const std::size_t args = a + ((tags.size() + 4) & ~std::size_t{3});
    if (tags.size() < 2 || tags[1] != 'i' || args > data.size() || data.size() - args < 4) return false;
    (void)big_endian_i32(data.data() + args);  // the mode: 0 normal, 1 and 2 MR (all calibrate the same here)
    ++out->exec;
  } else {
    ++out->other;
  }
  return true;
}

bool parse_element(std::span<const std::uint8_t> data, int depth, ControlParse* out) {
  if (data.size() < 4 || data.size() % 4 != 0) return false;
  static constexpr std::uint8_t kBundle[8] = {'#', 'b', 'u', 'n', 'd', 'l', 'e', 0};
  if (data.size() >= 8 && std::memcmp(data.data(), kBundle, 8) == 0) {
    if (depth >= kMaxBundleDepth || data.size() < 16) return false;
    std::size_t at = 16;  // "#bundle\0" and the time tag
    while (at < data.size()) {
      if (data.size() - at < 4) return false;
      const std::int32_t size = big_endian_i32(data.data() + at);
      at += 4;
      if (size <= 0 || static_cast<std::size_t>(size) > data.size() - at) return false;
      if (!parse_element(data.subspan(at, static_cast<std::size_t>(size)), depth + 1, out)) return false;
      at += static_cast<std::size_t>(size);
    }
    return true;
  }
  return parse_message(data, out);
}

}  // namespace

ControlParse parse_vmc_control(std::span<const std::uint8_t> datagram) {
  ControlParse out;
  if (!parse_element(datagram, 0, &out)) {
    out = ControlParse{};
    out.garbage = true;
  }
  return out;
}

std::string ControlPort::open(const std::string& host, int port) {
  close();
  addrinfo hints{};
  hints.ai_family = AF_UNSPEC;
  hints.ai_socktype = SOCK_DGRAM;
  hints.ai_flags = AI_PASSIVE;
  addrinfo* found = nullptr;
  const std::string service = std::to_string(port);
  if (const int e = ::getaddrinfo(host.empty() ? nullptr : host.c_str(), service.c_str(), &hints, &found);
      e != 0 || found == nullptr) {
    return "control port " + host + ":" + service + ": " + ::gai_strerror(e);
  }
  const int fd = ::socket(found->ai_family, SOCK_DGRAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
  if (fd < 0 || ::bind(fd, found->ai_addr, found->ai_addrlen) != 0) {
    const std::string why = "control port " + host + ":" + service + ": " + std::strerror(errno);
    if (fd >= 0) ::close(fd);
    ::freeaddrinfo(found);
    return why;
  }
  ::freeaddrinfo(found);
  sockaddr_storage bound{};
  socklen_t length = sizeof bound;
  if (::getsockname(fd, reinterpret_cast<sockaddr*>(&bound), &length) == 0) {
    if (bound.ss_family == AF_INET)
      port_ = ntohs(reinterpret_cast<const sockaddr_in*>(&bound)->sin_port);
    else if (bound.ss_family == AF_INET6)
      port_ = ntohs(reinterpret_cast<const sockaddr_in6*>(&bound)->sin6_port);
  }
  socket_ = fd;
  counters_ = {};
  return "";
}

void ControlPort::close() {
  if (socket_ >= 0) ::close(socket_);
  socket_ = -1;
}

int ControlPort::poll() {
  if (socket_ < 0) return 0;
  int requests = 0;
  for (int i = 0; i < kMaxDatagramsPerPoll; ++i) {
    const ssize_t n = ::recv(socket_, buffer_.data(), buffer_.size(), MSG_DONTWAIT | MSG_TRUNC);
    if (n < 0) break;  // EAGAIN: nothing more (or an error the next poll sees again)
    ++counters_.datagrams;
    if (static_cast<std::size_t>(n) > buffer_.size()) {  // truncated: not read whole
      ++counters_.garbage;
      continue;
    }
    const ControlParse p = parse_vmc_control({buffer_.data(), static_cast<std::size_t>(n)});
    if (p.garbage) {
      ++counters_.garbage;
      continue;
    }
    counters_.ready += static_cast<std::uint64_t>(p.ready);
    counters_.exec += static_cast<std::uint64_t>(p.exec);
    counters_.ignored += static_cast<std::uint64_t>(p.other);
    requests += p.exec;
  }
  return requests;
}

bool TerminalKeys::open() {
  // Only in the terminal's foreground: a background job changing or reading it is stopped.
  if (open_ || ::isatty(0) == 0 || in_background() || ::tcgetattr(0, &saved_) != 0) return false;
  termios raw = saved_;
  raw.c_lflag &= static_cast<tcflag_t>(~(ICANON | ECHO));
  raw.c_cc[VMIN] = 0;
  raw.c_cc[VTIME] = 0;
  if (::tcsetattr(0, TCSANOW, &raw) != 0) return false;
  open_ = true;
  return true;
}

void TerminalKeys::close() {
  if (!open_) return;
  if (in_background()) {  // in the background now: restoring would stop the daemon
    open_ = false;
    return;
  }
  (void)::tcsetattr(0, TCSANOW, &saved_);
  open_ = false;
}

int TerminalKeys::poll() {
  if (!open_ || in_background()) return 0;  // sent to the background meanwhile
  std::array<char, 64> keys{};
  // VMIN = VTIME = 0: read() returns at once with what was typed (0 bytes: nothing).
  const ssize_t n = ::read(0, keys.data(), keys.size());
  int requests = 0;
  for (ssize_t i = 0; i < n; ++i)
    requests += keys[static_cast<std::size_t>(i)] == 'c' || keys[static_cast<std::size_t>(i)] == 'C';
  return requests;
}

}  // namespace sparsecap::live
