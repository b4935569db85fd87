#include "sparsecap/live/status_line.h"

#include <algorithm>
#include <cerrno>
#include <cstdio>

#include "sparsecap/live/capture_daemon.h"

namespace sparsecap::live {

void StatusLine::on_frame(double, double latency_s, int live, int sensors, std::uint32_t tracked) {
  tracked_ = tracked;
  ++frames_;
  latency_sum_s_ += latency_s;
  if (latency_s > latency_max_s_) latency_max_s_ = latency_s;
  live_ = live;
  sensors_ = sensors;
}

void StatusLine::maybe_draw(double now_s, hal::SourceState state, const TPoseDetector& detector, const RunCounters& c) {
  if (!enabled_) return;
  if (last_draw_s_ < 0.0) last_draw_s_ = now_s;
  const double elapsed = now_s - last_draw_s_;
  if (elapsed < kPeriodS) return;
  char calibration[128];
  switch (detector.state()) {
    case TPoseState::kWaiting: {
      // "a sensor is not tracked" names them: the sensors untracked in the last frame.
      char names[64] = "";
      if (detector.last_rejection() == TPoseRejection::kNotTracked && set_ != nullptr) {
        int at = 0;
        for (int i = 0; i < sensors_ && i < set_->count && at < static_cast<int>(sizeof names) - 1; ++i) {
          if ((tracked_ >> i) & 1u) continue;
          const int n = std::snprintf(names + at, sizeof names - static_cast<std::size_t>(at), "%s%s", at > 0 ? " " : ": ",
                                      set_->sensors[static_cast<std::size_t>(i)].name_view().data());
          if (n < 0) break;
          at = std::min(at + n, static_cast<int>(sizeof names) - 1);
        }
      }
      std::snprintf(calibration, sizeof calibration, "waiting for T-pose (%s%s)", describe(detector.last_rejection()), names);
      break;
    }
    case TPoseState::kHolding:
      std::snprintf(calibration, sizeof calibration, "holding T-pose %3.0f%%", 100.0 * detector.hold_progress());
      break;
    case TPoseState::kCalibrated:
      std::snprintf(calibration, sizeof calibration, "calibrated");
      break;
  }
  // A take that is not growing says so at once (within kPeriodS).
  const char* record = !c.record_failing           ? ""
                       : c.record_errno == ENOSPC  ? " DISK FULL"
                       : c.record_errno == EDQUOT  ? " DISK QUOTA"
                       : c.record_errno == EFBIG   ? " FILE LIMIT"
                       : c.record_errno == 0       ? " NOT RECORDING"
                                                   : " WRITE ERROR";
  std::snprintf(text_.data(), text_.size(),
                "%-12s %6.1f Hz  latency %5.2f ms (max %5.2f)  live %d/%d  %s  rec %llu%s  vmc %llu",
                hal::describe(state), frames_ / elapsed, frames_ > 0 ? 1e3 * latency_sum_s_ / frames_ : 0.0,
                1e3 * latency_max_s_, live_, sensors_, calibration, static_cast<unsigned long long>(c.recorded), record,
                static_cast<unsigned long long>(c.streamed));
  std::fprintf(stderr, in_place_ ? "\r\033[K%s" : "%s\n", text_.data());
  std::fflush(stderr);
  drawn_ = in_place_;
  last_draw_s_ = now_s;
  frames_ = 0;
  latency_sum_s_ = latency_max_s_ = 0.0;
}

void StatusLine::clear() {
  if (!drawn_) return;
  std::fputs("\r\033[K", stderr);
  drawn_ = false;
}

}  // namespace sparsecap::live
