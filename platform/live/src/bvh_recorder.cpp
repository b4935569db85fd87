#include "sparsecap/live/bvh_recorder.h"

#include <cerrno>
#include <chrono>
#include <cstring>

#include <sys/stat.h>
#include <unistd.h>

namespace sparsecap::live {

BvhRecorder::~BvhRecorder() { close(); }

std::string BvhRecorder::open(const std::string& path, const Skeleton& skeleton, double frame_time_s,
                              double sync_interval_s, SyncMode mode) {
  close();
  mode_ = mode;
  if (skeleton.joint_count() < 1) return "the skeleton has no joints";
  if (!(frame_time_s > 0.0 && frame_time_s < 10.0) || !(sync_interval_s > 0.0)) {
    return "the frame time must lie in (0, 10) s and the sync interval be positive";
  }
  sync_interval_s_ = sync_interval_s;
  frames_ = write_errors_ = syncs_ = frames_lost_ = 0;
  failing_ = false;
  last_errno_ = 0;
  synced_frames_ = ~0ull;
  last_sync_s_ = -1.0;
  initial_frame_time_s_ = frame_time_s;
  {
    std::lock_guard lock(timing_mutex_);
    last_frame_s_ = -1.0;
    interval_sum_s_ = 0.0;
    intervals_ = 0;
  }

  // The header, synced (platform/bvh_writer.h: the one BVH writer, streaming mode).
  if (std::string why = take_.open(path, skeleton, frame_time_s); !why.empty()) return why;
  if (mode_ == SyncMode::background) {
    stop_ = false;
    sync_thread_ = std::thread([this] {
      std::unique_lock lock(stop_mutex_);
      while (!stop_cv_.wait_for(lock, std::chrono::duration<double>(sync_interval_s_), [this] { return stop_; })) {
        (void)sync();
      }
    });
  }
  return "";
}

Result BvhRecorder::write_frame(const Pose& pose, double now_s) {
  if (!take_.is_open()) return Result::invalid_argument;
  if (const int error = take_.append(pose); error != 0) {
    last_errno_.store(error, std::memory_order_relaxed);
    failing_.store(true, std::memory_order_relaxed);
    ++frames_lost_;
    ++write_errors_;
    return Result::io_error;
  }
  failing_.store(false, std::memory_order_relaxed);
  {
    std::lock_guard lock(timing_mutex_);
    const double dt = now_s - last_frame_s_;
    if (last_frame_s_ >= 0.0 && dt > 0.0 && dt <= kMaxFrameGapS) {
      interval_sum_s_ += dt;
      ++intervals_;
    }
    last_frame_s_ = now_s;
  }
  ++frames_;
  if (mode_ == SyncMode::background) return Result::ok;
  if (last_sync_s_ < 0.0) last_sync_s_ = now_s;
  if (now_s - last_sync_s_ >= sync_interval_s_) {
    last_sync_s_ = now_s;
    return sync();
  }
  return Result::ok;
}

Result BvhRecorder::sync() {
  if (!take_.is_open()) return Result::invalid_argument;
  std::lock_guard lock(sync_mutex_);
  // The lines first, then the count that covers them (on disk at the next sync, or at close):
  // the count on disk never exceeds the lines on disk (BvhTakeStream::rewrite_fields).
  const std::uint64_t frames = frames_.load();
  if (synced_frames_ == frames) return Result::ok;
  if (take_.rewrite_fields(frames, current_frame_time_s()) != 0) {
    ++write_errors_;
    return Result::io_error;
  }
  synced_frames_ = frames;
  ++syncs_;
  return Result::ok;
}

double BvhRecorder::current_frame_time_s() const {
  std::lock_guard lock(timing_mutex_);
  // The opening value until two lines measure one.
  return intervals_ > 0 ? interval_sum_s_ / static_cast<double>(intervals_) : initial_frame_time_s_;
}

void BvhRecorder::close() {
  if (sync_thread_.joinable()) {
    {
      std::lock_guard lock(stop_mutex_);
      stop_ = true;
    }
    stop_cv_.notify_all();
    sync_thread_.join();
  }
  if (!take_.is_open()) return;
  (void)sync();
  std::lock_guard lock(sync_mutex_);
  take_.close(frames_.load(), current_frame_time_s());  // no partial line, the final fields, fdatasync
}

std::string BvhRecorder::check_path(const std::string& path) {
  if (path.empty()) return "no take path";
  struct stat st {};
  if (::stat(path.c_str(), &st) == 0) {
    if (!S_ISREG(st.st_mode)) {
      const char* what = S_ISDIR(st.st_mode)    ? "is a directory"
                         : S_ISCHR(st.st_mode)  ? "is a character device"
                         : S_ISBLK(st.st_mode)  ? "is a block device"
                         : S_ISFIFO(st.st_mode) ? "is a FIFO"
                                                : "is not a regular file";
      return path + ": " + what + " (a take must be a regular file)";
    }
    if (::access(path.c_str(), W_OK) != 0) return path + ": " + std::strerror(errno);
    return "";
  }
  if (errno != ENOENT) return path + ": " + std::strerror(errno);
  const std::size_t slash = path.rfind('/');
  const std::string folder = slash == std::string::npos ? "." : slash == 0 ? "/" : path.substr(0, slash);
  if (::stat(folder.c_str(), &st) != 0) return path + ": folder " + folder + ": " + std::strerror(errno);
  if (!S_ISDIR(st.st_mode)) return path + ": " + folder + " is not a directory";
  if (::access(folder.c_str(), W_OK | X_OK) != 0) return path + ": folder " + folder + ": " + std::strerror(errno);
  return "";
}

}  // namespace sparsecap::live
