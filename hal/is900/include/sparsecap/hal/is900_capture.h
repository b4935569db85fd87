// Raw byte captures of a serial link with host receive times, and their replay as a
// TrackerSource (docs/hal.md, "Raw capture format").
//
// File: a 16-byte header, then chunks until the end of the file. Every integer little-endian,
// written byte by byte (the same file on x86 and ARM).
//   header: "SCRAWCAP" (8 bytes), version u32 = 1, reserved u32 = 0
//   chunk:  kind u8, 3 reserved zero bytes, length u32 (<= kRawCaptureMaxChunk), host time f64
//           (IEEE-754 bits as u64, seconds on the driver's monotonic clock), length bytes
//   kinds:  1 received and fed to the parser, 2 received and discarded (drained after `c`),
//           3 sent (commands), 4 parser reset (length 0: flush, watchdog, reconnect)
// Replaying kind 1 bytes with the kind 4 resets through the same parser and frame assembler
// gives the frames the driver made, with the recorded host times.
#pragma once

#include <array>
#include <cstdint>
#include <cstdio>
#include <span>

#include "sparsecap/hal/is900_frames.h"
#include "sparsecap/hal/is900_protocol.h"
#include "sparsecap/hal/is900_source.h"
#include "sparsecap/hal/tracker_source.h"

namespace sparsecap::hal {

inline constexpr int kRawCaptureVersion = 1;
inline constexpr int kRawCaptureHeaderBytes = 16;
inline constexpr int kRawCaptureChunkHeaderBytes = 16;
/// Longest chunk payload; longer writes are split.
inline constexpr int kRawCaptureMaxChunk = 4096;

enum class RawCaptureKind : std::uint8_t { received = 1, discarded = 2, sent = 3, parser_reset = 4 };

/// Writes a capture file. Buffered through stdio (allocated at open); close() flushes.
class RawCaptureWriter {
 public:
  RawCaptureWriter() = default;
  ~RawCaptureWriter() { (void)close(); }
  RawCaptureWriter(const RawCaptureWriter&) = delete;
  RawCaptureWriter& operator=(const RawCaptureWriter&) = delete;

  /// Creates (truncates) path and writes the header. io_error when that fails; invalid_argument
  /// when already open or path is null.
  [[nodiscard]] Result open(const char* path);
  /// Appends one chunk (split beyond kRawCaptureMaxChunk). io_error when not open or the write fails.
  [[nodiscard]] Result write(RawCaptureKind kind, double host_time_s, std::span<const std::uint8_t> bytes);
  /// Flushes and closes; io_error when the flush failed. Harmless when closed.
  [[nodiscard]] Result close();
  bool is_open() const { return file_ != nullptr; }

 private:
  std::FILE* file_ = nullptr;
};

/// One chunk read back; bytes point into the reader and stay valid until the next call.
struct RawCaptureChunk {
  RawCaptureKind kind = RawCaptureKind::received;
  double host_time_s = 0.0;
  std::span<const std::uint8_t> bytes{};
};

/// Reads a capture file chunk by chunk into a fixed buffer (no allocation beyond stdio's).
class RawCaptureReader {
 public:
  RawCaptureReader() = default;
  ~RawCaptureReader() { close(); }
  RawCaptureReader(const RawCaptureReader&) = delete;
  RawCaptureReader& operator=(const RawCaptureReader&) = delete;

  /// Opens and checks the header. io_error when the file cannot be opened or read;
  /// invalid_argument for anything but a regular file (a folder, a device, a FIFO: refused
  /// before a byte is read, never blocking) and for a wrong magic, version or reserved field.
  [[nodiscard]] Result open(const char* path);
  /// The next chunk: ok; no_data at the end of the file; invalid_argument for a truncated chunk,
  /// an unknown kind, nonzero reserved bytes, a length beyond kRawCaptureMaxChunk, a parser reset
  /// with bytes, or a non-finite time; io_error for a read error.
  [[nodiscard]] Result next(RawCaptureChunk* out);
  void close();

 private:
  std::FILE* file_ = nullptr;
  std::array<std::uint8_t, kRawCaptureMaxChunk> buffer_{};
};

/// How a replay is timed.
enum class ReplayPacing : std::uint8_t {
  as_fast_as_possible,  ///< every read_frame returns the next frame at once
  recorded,             ///< data is released when the clock reaches start + (t - t_first) / speed
};

struct Is900CaptureReplayConfig {
  FixedPath path{};        ///< the capture file
  Is900LinkConfig link{};  ///< the same stations and list the capture was made with
  ReplayPacing pacing = ReplayPacing::as_fast_as_possible;
  double speed = 1.0;  ///< recorded pacing: > 0, 2 = twice as fast

  /// path.set(p).
  [[nodiscard]] Result set_path(std::string_view p) { return path.set(p); }
};

/// Replays a raw capture through the IS-900 parser and frame assembler. Frames carry the
/// recorded host times (in both pacings) and are returned in order, none skipped. At the end of
/// the file read_frame returns no_data (state finished); a partial frame at the end is dropped.
class Is900CaptureReplaySource final : public TrackerSource, private Is900EventSink {
 public:
  Is900CaptureReplaySource(const Is900CaptureReplayConfig& config, Clock& clock);

 protected:
  Result _open(int* out_sensor_count) override;
  Result _start() override;
  Result _read_frame(double timeout_s, SourceFrame* out) override;
  void _close() override;

 private:
  void on_data(const Is900DataEvent& event) override;

  Is900CaptureReplayConfig config_;
  Clock& clock_;
  RawCaptureReader reader_{};
  Is900Parser parser_{};
  Is900ParserTally tally_{};
  Is900FrameAssembler assembler_{};
  FrameQueue queue_{};
  RawCaptureChunk chunk_{};
  bool have_chunk_ = false;
  bool have_first_time_ = false;
  double first_time_s_ = 0.0;
  double start_s_ = 0.0;
  double feed_time_ = 0.0;
};

}  // namespace sparsecap::hal
