#include "sparsecap/live/status_line.h"

#include <cstdio>

#include "sparsecap/live/capture_daemon.h"

namespace sparsecap::live {

void StatusLine::on_frame(double, double latency_s, int live, int sensors) {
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
  char calibration[64];
  switch (detector.state()) {
    case TPoseState::kWaiting:
      std::snprintf(calibration, sizeof calibration, "waiting for T-pose (%s)", describe(detector.last_rejection()));
      break;
    case TPoseState::kHolding:
      std::snprintf(calibration, sizeof calibration, "holding T-pose %3.0f%%", 100.0 * detector.hold_progress());
      break;
    case TPoseState::kCalibrated:
      std::snprintf(calibration, sizeof calibration, "calibrated");
      break;
  }
  std::snprintf(text_.data(), text_.size(),
                "%-12s %6.1f Hz  latency %5.2f ms (max %5.2f)  live %d/%d  %s  rec %llu  vmc %llu",
                hal::describe(state), frames_ / elapsed, frames_ > 0 ? 1e3 * latency_sum_s_ / frames_ : 0.0,
                1e3 * latency_max_s_, live_, sensors_, calibration, static_cast<unsigned long long>(c.recorded),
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
