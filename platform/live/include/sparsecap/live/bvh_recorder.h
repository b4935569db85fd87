// A BVH take written while it is captured, built to survive a crash or a power cut
// (docs/run.md, "Recording guarantee"):
//   - the bytes are platform/bvh_writer.h's take (BvhTakeStream, the one BVH writer): after
//     close() they equal `sparsecap replay`'s take of the same frames and frame time;
//   - the header (skeleton, root 6 channels Xposition Yposition Zposition Zrotation Xrotation
//     Yrotation, joints Zrotation Xrotation Yrotation, End Sites) is written and synced at open;
//   - every frame is one line formatted into a buffer sized at open and handed to the kernel by
//     one pwrite() at the end of the last whole line: once write_frame() returns, the line
//     survives the process being killed (kill -9, a crash);
//   - at most every sync_interval_s the `Frames:` field (fixed width, right-aligned) is rewritten
//     in place with the count so far, and the `Frame Time:` field (fixed width, 24 characters,
//     right-aligned shortest decimal) with the
//     period the lines measure (the mean time between consecutive lines, gaps longer than
//     kMaxFrameGapS left out: lines x frame time is the stream's duration without its link
//     losses), and the file is fdatasync'ed: a power cut loses at most the
//     frames of the last interval, and leaves at most one incomplete last line. With
//     SyncMode::background a thread of the recorder does this (an fdatasync can take hundreds of
//     milliseconds on a busy SD card; the frame loop must not wait for it); with
//     SyncMode::in_frame_loop write_frame() does it itself (no thread);
//   - a reader must trust the frame lines over the count and drop an incomplete last line
//     (tools/bvh BvhReadOptions::trust_frame_lines); close() writes the exact count, so a take
//     that ended cleanly reads with any BVH reader;
//   - a write that fails (a full disk, ENOSPC; the file size limit, EFBIG, with SIGXFSZ
//     ignored; any other error) never leaves part of a line: the file is truncated back to the
//     last whole line, the frame is not counted, writing_failed() says so at once, and the
//     next frame tries again at the same place: when space returns the take goes on in the
//     same file, every line whole (the frames in between are missing, not torn).
// Positions are written in centimetres (the cmu-daz unit); a value that is not finite is written
// as 0 (the line stays readable). write_frame() never allocates.
#pragma once

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "sparsecap/core/pose.h"
#include "sparsecap/core/result.h"
#include "sparsecap/core/skeleton.h"
#include "sparsecap/platform/bvh_writer.h"

namespace sparsecap::live {

class BvhRecorder {
 public:
  /// Who runs the periodic sync.
  enum class SyncMode { background, in_frame_loop };

  /// Digits of the Frames: field: room for 10^10 - 1 frames (over a year at 240 Hz).
  static constexpr int kFramesFieldWidth = platform::kBvhTakeFieldWidths.frames;
  /// Longest time between two lines that counts towards the frame time; a longer one is a gap
  /// (link loss, box reboot), which a BVH take cannot hold.
  static constexpr double kMaxFrameGapS = 0.25;

  BvhRecorder() = default;
  ~BvhRecorder();
  BvhRecorder(const BvhRecorder&) = delete;
  BvhRecorder& operator=(const BvhRecorder&) = delete;

  /// Creates (replaces) the file and writes the header of skeleton (which must outlive the
  /// recorder) with the given frame time (replaced by the measured one from the second frame
  /// on). Returns "" or why it failed (the file cannot be created or written, frame time not in
  /// (0, 10) s, interval not positive, no joints).
  std::string open(const std::string& path, const Skeleton& skeleton, double frame_time_s, double sync_interval_s,
                   SyncMode mode = SyncMode::background);
  /// Checks, before anything is captured, that a take can be recorded at path: an existing path
  /// must be a regular file (not a folder, a device such as /dev/full, a FIFO), a new one must
  /// be in an existing folder this process may write. Returns "" or "PATH: why". Creates
  /// nothing; a disk that fills later is handled by write_frame().
  static std::string check_path(const std::string& path);

  /// Appends one frame (a pose of the skeleton) captured at monotonic time now_s (the times
  /// give the frame time), and syncs when the interval has passed. io_error when the write failed (the frame is not
  /// counted, the file is cut back to the previous whole line, writing_failed() becomes true until a write succeeds),
  /// invalid_argument when not open.
  [[nodiscard]] Result write_frame(const Pose& pose, double now_s);
  /// Writes the count and syncs now. io_error when that failed.
  [[nodiscard]] Result sync();
  /// Stops the sync thread, sync() and close; harmless when not open.
  void close();

  bool is_open() const { return take_.is_open(); }
  std::uint64_t frames_written() const { return frames_.load(); }
  std::uint64_t write_errors() const { return write_errors_.load(); }
  std::uint64_t syncs() const { return syncs_.load(); }
  /// The frame time the header holds after the next sync: measured once two frames are written.
  double current_frame_time_s() const;
  /// True from a failed frame write until the next successful one: the take is not growing
  /// (the status line and the VMC sender may read it from any thread).
  bool writing_failed() const { return failing_.load(std::memory_order_relaxed); }
  /// errno of the last failed frame write (ENOSPC, EFBIG, EDQUOT, EIO...), 0 before any.
  int last_write_errno() const { return last_errno_.load(std::memory_order_relaxed); }
  /// Frame writes that failed since open (each one frame missing from the take).
  std::uint64_t frames_lost() const { return frames_lost_.load(); }

 private:
  platform::BvhTakeStream take_;  ///< the file (the one BVH writer, streaming mode)
  double initial_frame_time_s_ = 0.0;
  mutable std::mutex timing_mutex_;  ///< the three below, written by write_frame, read by sync
  double last_frame_s_ = -1.0;       ///< time of the last line, < 0 before the first
  double interval_sum_s_ = 0.0;      ///< sum of the times between lines, gaps left out
  std::uint64_t intervals_ = 0;
  double sync_interval_s_ = 0.5;
  double last_sync_s_ = -1.0;
  SyncMode mode_ = SyncMode::background;
  std::atomic<std::uint64_t> frames_{0}, write_errors_{0}, syncs_{0}, frames_lost_{0};
  std::atomic<bool> failing_{false};
  std::atomic<int> last_errno_{0};
  std::uint64_t synced_frames_ = ~0ull;
  std::mutex sync_mutex_;  ///< sync() from the thread and from close()
  std::mutex stop_mutex_;
  std::condition_variable stop_cv_;
  bool stop_ = false;
  std::thread sync_thread_;
};

}  // namespace sparsecap::live
