#include "sparsecap/hal/is900_capture.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cmath>
#include <cstring>

namespace sparsecap::hal {

namespace {

constexpr std::array<std::uint8_t, 8> kMagic = {'S', 'C', 'R', 'A', 'W', 'C', 'A', 'P'};

void put_u32(std::uint8_t* p, std::uint32_t v) {
  for (int i = 0; i < 4; ++i) p[i] = static_cast<std::uint8_t>(v >> (8 * i));
}
void put_u64(std::uint8_t* p, std::uint64_t v) {
  for (int i = 0; i < 8; ++i) p[i] = static_cast<std::uint8_t>(v >> (8 * i));
}
std::uint32_t get_u32(const std::uint8_t* p) {
  std::uint32_t v = 0;
  for (int i = 0; i < 4; ++i) v |= static_cast<std::uint32_t>(p[i]) << (8 * i);
  return v;
}
std::uint64_t get_u64(const std::uint8_t* p) {
  std::uint64_t v = 0;
  for (int i = 0; i < 8; ++i) v |= static_cast<std::uint64_t>(p[i]) << (8 * i);
  return v;
}

bool known_kind(std::uint8_t k) { return k >= 1 && k <= 4; }

}  // namespace

// ---------------------------------------------------------------------------------------------
// Writer
// ---------------------------------------------------------------------------------------------

Result RawCaptureWriter::open(const char* path) {
  if (file_ != nullptr || path == nullptr) return Result::invalid_argument;
  file_ = std::fopen(path, "wb");
  if (file_ == nullptr) return Result::io_error;
  std::array<std::uint8_t, kRawCaptureHeaderBytes> header{};
  std::memcpy(header.data(), kMagic.data(), kMagic.size());
  put_u32(header.data() + 8, kRawCaptureVersion);
  put_u32(header.data() + 12, 0);
  if (std::fwrite(header.data(), 1, header.size(), file_) != header.size()) {
    (void)close();
    return Result::io_error;
  }
  return Result::ok;
}

Result RawCaptureWriter::write(RawCaptureKind kind, double host_time_s, std::span<const std::uint8_t> bytes) {
  if (file_ == nullptr) return Result::io_error;
  std::size_t done = 0;
  do {
    const std::size_t n = std::min(bytes.size() - done, static_cast<std::size_t>(kRawCaptureMaxChunk));
    std::array<std::uint8_t, kRawCaptureChunkHeaderBytes> h{};
    h[0] = static_cast<std::uint8_t>(kind);
    put_u32(h.data() + 4, static_cast<std::uint32_t>(n));
    std::uint64_t bits = 0;
    std::memcpy(&bits, &host_time_s, sizeof bits);
    put_u64(h.data() + 8, bits);
    if (std::fwrite(h.data(), 1, h.size(), file_) != h.size()) return Result::io_error;
    if (n > 0 && std::fwrite(bytes.data() + done, 1, n, file_) != n) return Result::io_error;
    done += n;
  } while (done < bytes.size());
  return Result::ok;
}

Result RawCaptureWriter::close() {
  if (file_ == nullptr) return Result::ok;
  const bool ok = std::fflush(file_) == 0;
  const bool closed = std::fclose(file_) == 0;
  file_ = nullptr;
  return ok && closed ? Result::ok : Result::io_error;
}

// ---------------------------------------------------------------------------------------------
// Reader
// ---------------------------------------------------------------------------------------------

Result RawCaptureReader::open(const char* path) {
  close();
  if (path == nullptr) return Result::invalid_argument;
  // Checked for type before a byte is read: O_NONBLOCK so that a FIFO without a writer cannot
  // block the open, then anything but a regular file (a folder, a device, a FIFO) is refused.
  const int fd = ::open(path, O_RDONLY | O_CLOEXEC | O_NONBLOCK | O_NOCTTY);
  if (fd < 0) return Result::io_error;
  struct stat st {};
  if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
    ::close(fd);
    return Result::invalid_argument;
  }
  (void)::fcntl(fd, F_SETFL, ::fcntl(fd, F_GETFL) & ~O_NONBLOCK);
  file_ = ::fdopen(fd, "rb");
  if (file_ == nullptr) {
    ::close(fd);
    return Result::io_error;
  }
  std::array<std::uint8_t, kRawCaptureHeaderBytes> header{};
  const std::size_t got = std::fread(header.data(), 1, header.size(), file_);
  if (got != header.size()) {
    const bool error = std::ferror(file_) != 0;
    close();
    return error ? Result::io_error : Result::invalid_argument;
  }
  if (std::memcmp(header.data(), kMagic.data(), kMagic.size()) != 0 ||
      get_u32(header.data() + 8) != static_cast<std::uint32_t>(kRawCaptureVersion) ||
      get_u32(header.data() + 12) != 0) {
    close();
    return Result::invalid_argument;
  }
  return Result::ok;
}

Result RawCaptureReader::next(RawCaptureChunk* out) {
  if (file_ == nullptr || out == nullptr) return Result::invalid_argument;
  std::array<std::uint8_t, kRawCaptureChunkHeaderBytes> h{};
  const std::size_t got = std::fread(h.data(), 1, h.size(), file_);
  if (got == 0 && std::feof(file_) != 0) return Result::no_data;
  if (got != h.size()) return std::ferror(file_) != 0 ? Result::io_error : Result::invalid_argument;
  const std::uint32_t length = get_u32(h.data() + 4);
  if (!known_kind(h[0]) || h[1] != 0 || h[2] != 0 || h[3] != 0 ||
      length > static_cast<std::uint32_t>(kRawCaptureMaxChunk)) {
    return Result::invalid_argument;
  }
  const auto kind = static_cast<RawCaptureKind>(h[0]);
  if (kind == RawCaptureKind::parser_reset && length != 0) return Result::invalid_argument;
  const std::uint64_t bits = get_u64(h.data() + 8);
  double t = 0;
  std::memcpy(&t, &bits, sizeof t);
  if (!std::isfinite(t)) return Result::invalid_argument;
  if (length > 0 && std::fread(buffer_.data(), 1, length, file_) != length) {
    return std::ferror(file_) != 0 ? Result::io_error : Result::invalid_argument;
  }
  out->kind = kind;
  out->host_time_s = t;
  out->bytes = std::span<const std::uint8_t>(buffer_.data(), length);
  return Result::ok;
}

void RawCaptureReader::close() {
  if (file_ != nullptr) std::fclose(file_);
  file_ = nullptr;
}

// ---------------------------------------------------------------------------------------------
// Replay source
// ---------------------------------------------------------------------------------------------

Is900CaptureReplaySource::Is900CaptureReplaySource(const Is900CaptureReplayConfig& config, Clock& clock)
    : config_(config), clock_(clock) {}

Result Is900CaptureReplaySource::_open(int* out_sensor_count) {
  if (config_.path.empty() || config_.path.chars.back() != 0 || !(config_.speed > 0) || !std::isfinite(config_.speed)) {
    return Result::invalid_argument;
  }
  Is900Config pc;
  if (const Result r = config_.link.parser_config(&pc); failed(r)) return r;
  parser_.reset();
  if (const Result r = parser_.configure(pc); failed(r)) return r;
  tally_.on_parser_reset();
  if (const Result r = reader_.open(config_.path.c_str()); failed(r)) {
    set_last_error("cannot open or read the capture header");
    return r;
  }
  assembler_.configure(config_.link.stations.sensor_count(), config_.link.timestamp_us);
  queue_.clear();
  have_chunk_ = false;
  have_first_time_ = false;
  *out_sensor_count = config_.link.stations.sensor_count();
  return Result::ok;
}

Result Is900CaptureReplaySource::_start() {
  start_s_ = clock_.now_s();
  set_state(SourceState::streaming);
  return Result::ok;
}

void Is900CaptureReplaySource::on_data(const Is900DataEvent& event) {
  assembler_.on_record(event, feed_time_, queue_, mutable_stats());
}

Result Is900CaptureReplaySource::_read_frame(double timeout_s, SourceFrame* out) {
  const double deadline = clock_.now_s() + timeout_s;
  SourceStats& stats = mutable_stats();
  while (true) {
    if (queue_.pop_oldest(out)) return Result::ok;
    if (!have_chunk_) {
      const Result r = reader_.next(&chunk_);
      if (r == Result::no_data) {
        set_state(SourceState::finished);
        return Result::no_data;
      }
      if (failed(r)) {
        set_last_error("malformed or unreadable capture chunk");
        set_state(SourceState::finished);
        return r;
      }
      have_chunk_ = true;
      if (!have_first_time_) {
        have_first_time_ = true;
        first_time_s_ = chunk_.host_time_s;
      }
    }
    if (config_.pacing == ReplayPacing::recorded) {
      const double due = start_s_ + (chunk_.host_time_s - first_time_s_) / config_.speed;
      if (due > clock_.now_s()) {
        if (due > deadline) {
          clock_.sleep_until(deadline);
          return Result::timeout;
        }
        clock_.sleep_until(due);
      }
    }
    have_chunk_ = false;
    switch (chunk_.kind) {
      case RawCaptureKind::received:
        stats.bytes_received += chunk_.bytes.size();
        feed_time_ = chunk_.host_time_s;
        parser_.feed(chunk_.bytes, *this);
        tally_.update(parser_, stats);
        break;
      case RawCaptureKind::discarded:
        stats.bytes_received += chunk_.bytes.size();
        stats.bytes_discarded += chunk_.bytes.size();
        break;
      case RawCaptureKind::sent: stats.bytes_sent += chunk_.bytes.size(); break;
      case RawCaptureKind::parser_reset:
        parser_.reset();
        tally_.on_parser_reset();
        assembler_.reset();
        break;
    }
  }
}

void Is900CaptureReplaySource::_close() {
  reader_.close();
  queue_.clear();
}

}  // namespace sparsecap::hal
