#include "sparsecap/live/bvh_recorder.h"

#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <chrono>
#include <functional>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include "sparsecap/platform/text_file.h"

namespace sparsecap::live {
namespace {

constexpr float kUnitsPerMetre = 100.0f;  // centimetres in the file

/// Writes all of data at offset; 0, or the errno of the failure (ENOSPC when the kernel wrote
/// nothing and said nothing).
int write_all_at(int fd, const char* data, std::size_t size, std::uint64_t offset) {
  while (size > 0) {
    const ssize_t n = ::pwrite(fd, data, size, static_cast<off_t>(offset));
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) return errno != 0 ? errno : EIO;
    if (n == 0) return ENOSPC;
    data += n;
    size -= static_cast<std::size_t>(n);
    offset += static_cast<std::uint64_t>(n);
  }
  return 0;
}

void append_vec(std::string& out, const Vec3& v) {
  char text[96];
  std::snprintf(text, sizeof text, "%.6g %.6g %.6g", static_cast<double>(v.x() * kUnitsPerMetre),
                static_cast<double>(v.y() * kUnitsPerMetre), static_cast<double>(v.z() * kUnitsPerMetre));
  out += text;
}

/// Appends one value, the shortest decimal that reads back as the same float, and a separator.
char* put_value(char* at, char* end, float value, char separator) {
  const std::to_chars_result r = std::to_chars(at, end - 1, value);
  *r.ptr = separator;
  return r.ptr + 1;
}

}  // namespace

BvhRecorder::~BvhRecorder() { close(); }

std::string BvhRecorder::open(const std::string& path, const Skeleton& skeleton, double frame_time_s, double sync_interval_s,
                              SyncMode mode) {
  close();
  mode_ = mode;
  if (skeleton.joint_count() < 1) return "the skeleton has no joints";
  if (!(frame_time_s > 0.0 && frame_time_s < 10.0) || !(sync_interval_s > 0.0)) {
    return "the frame time must lie in (0, 10) s and the sync interval be positive";
  }
  skeleton_ = &skeleton;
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

  // Depth-first order, children in index order (the skeleton's own order when it came from BVH).
  std::string header = "HIERARCHY\n";
  order_.clear();
  std::function<void(JointIndex, int)> write_joint = [&](JointIndex j, int depth) {
    const std::string indent(static_cast<std::size_t>(depth), '\t');
    order_.push_back(j);
    header += indent + (j == 0 ? "ROOT " : "JOINT ") + std::string(skeleton.name(j)) + "\n" + indent + "{\n";
    header += indent + "\tOFFSET ";
    append_vec(header, skeleton.rest_offset(j));
    header += "\n" + indent +
              (j == 0 ? "\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n"
                      : "\tCHANNELS 3 Zrotation Xrotation Yrotation\n");
    bool children = false;
    for (JointIndex c = j + 1; c < skeleton.joint_count(); ++c) {
      if (skeleton.parent(c) == j) {
        write_joint(c, depth + 1);
        children = true;
      }
    }
    if (!children) {
      header += indent + "\tEnd Site\n" + indent + "\t{\n" + indent + "\t\tOFFSET ";
      append_vec(header, skeleton.has_end_site(j) ? skeleton.end_site_offset(j) : Vec3::Zero());
      header += "\n" + indent + "\t}\n";
    }
    header += indent + "}\n";
  };
  write_joint(0, 0);
  header += "MOTION\nFrames: ";
  frames_field_offset_ = header.size();
  header += std::string(kFramesFieldWidth - 1, ' ') + "0\n";
  // Fixed width (%.9f of a value below 10 s: 11 characters), rewritten in place by sync().
  header += "Frame Time: ";
  frame_time_field_offset_ = header.size();
  char frame_time[64];
  std::snprintf(frame_time, sizeof frame_time, "%.9f\n", frame_time_s);
  header += frame_time;
  // 16 bytes per value is more than the longest float to_chars writes plus the separator.
  line_.assign((order_.size() * 3 + 3) * 16 + 2, 0);

  fd_ = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd_ < 0) return path + ": " + std::strerror(errno);
  if (!platform::write_all(fd_, header.data(), header.size()) || ::fdatasync(fd_) != 0) {
    const std::string why = path + ": " + std::strerror(errno);
    ::close(fd_);
    fd_ = -1;
    return why;
  }
  end_ = header.size();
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
  if (fd_ < 0) return Result::invalid_argument;
  char* at = line_.data();
  char* const end = line_.data() + line_.size();
  const Vec3 root = (pose.local_translations[0] - skeleton_->rest_offset(0)) * kUnitsPerMetre;
  for (int a = 0; a < 3; ++a) at = put_value(at, end, root[a], ' ');
  for (JointIndex j : order_) {
    // ZXY: R = Rz(a0) Rx(a1) Ry(a2), listed in the CHANNELS order.
    const Vec3 angles = euler_from_quat(EulerOrder::kZXY, pose.local_rotations[static_cast<std::size_t>(j)]) *
                        radians_to_degrees(1.0f);
    for (int a = 0; a < 3; ++a) at = put_value(at, end, std::isfinite(angles[a]) ? angles[a] : 0.0f, ' ');
  }
  at[-1] = '\n';
  const auto size = static_cast<std::size_t>(at - line_.data());
  if (const int error = write_all_at(fd_, line_.data(), size, end_); error != 0) {
    // Never a torn line: cut the file back to the last whole one (shrinking needs no space).
    // Should that fail too, the next write at end_ covers the part, and close() cuts again.
    (void)::ftruncate(fd_, static_cast<off_t>(end_));
    last_errno_.store(error, std::memory_order_relaxed);
    failing_.store(true, std::memory_order_relaxed);
    ++frames_lost_;
    ++write_errors_;
    return Result::io_error;
  }
  end_ += size;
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
  if (fd_ < 0) return Result::invalid_argument;
  std::lock_guard lock(sync_mutex_);
  // The lines first, then the count that covers them (on disk at the next sync, or at close):
  // the count on disk never exceeds the lines on disk.
  const std::uint64_t frames = frames_.load();
  if (synced_frames_ == frames) return Result::ok;
  char field[kFramesFieldWidth + 1];
  std::snprintf(field, sizeof field, "%*llu", kFramesFieldWidth, static_cast<unsigned long long>(frames));
  char frame_time[32];
  const int frame_time_width = std::snprintf(frame_time, sizeof frame_time, "%.9f", current_frame_time_s());
  if (::fdatasync(fd_) != 0 ||
      ::pwrite(fd_, frame_time, static_cast<std::size_t>(frame_time_width), static_cast<off_t>(frame_time_field_offset_)) !=
          frame_time_width ||
      ::pwrite(fd_, field, kFramesFieldWidth, static_cast<off_t>(frames_field_offset_)) != kFramesFieldWidth) {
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
  if (fd_ < 0) return;
  (void)::ftruncate(fd_, static_cast<off_t>(end_));  // no partial line, whatever happened
  (void)sync();
  (void)::fdatasync(fd_);  // the final count
  ::close(fd_);
  fd_ = -1;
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
