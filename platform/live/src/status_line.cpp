#include "sparsecap/live/status_line.h"

#include <algorithm>
#include <cerrno>
#include <cstdarg>
#include <cstdio>
#include <ctime>

#include "sparsecap/live/capture_daemon.h"

namespace sparsecap::live {
namespace {

/// Appends printf-style text at *at in out, truncated to fit; *at stays within out. (C varargs
/// with the format attribute, so that the compilers check every call's format.)
[[gnu::format(printf, 3, 4)]] void append(std::span<char> out, std::size_t* at, const char* format, ...) {
  if (*at + 1 >= out.size()) return;
  std::va_list args;
  va_start(args, format);
  const int n = std::vsnprintf(out.data() + *at, out.size() - *at, format, args);
  va_end(args);
  if (n > 0) *at = std::min(out.size() - 1, *at + static_cast<std::size_t>(n));
}

/// Appends a check as format_check writes it.
void append_check(std::span<char> out, std::size_t* at, const TPoseCheck& check, const SensorSet& set) {
  if (*at + 1 >= out.size()) return;
  const int n = format_check(check, set, out.subspan(*at));
  if (n > 0) *at = std::min(out.size() - 1, *at + static_cast<std::size_t>(n));
}

/// "PREFIXwaiting for T-pose (WHY)": the last step's failing check, or the best window's when
/// the last step failed none, or the detector's last rejection.
void append_waiting_for_tpose(std::span<char> out, std::size_t* at, const char* prefix, const TPoseDetector& detector,
                              const SensorSet& set) {
  append(out, at, "%swaiting for T-pose (", prefix);
  const TPoseCheck& check =
      detector.last_check().rejection != TPoseRejection::kNone ? detector.last_check() : detector.best_check();
  if (check.rejection != TPoseRejection::kNone)
    append_check(out, at, check, set);
  else
    append(out, at, "%s", describe(detector.last_rejection()));
  append(out, at, ")");
}

}  // namespace

StatusLine::StatusLine(bool enabled, bool in_place) : enabled_(enabled), in_place_(in_place) {
  ::tzset();  // the time zone read now, not when the first calibration's time is formatted
}

void StatusLine::on_frame(double, double latency_s, int live, int sensors, std::uint32_t tracked) {
  tracked_ = tracked;
  ++frames_;
  latency_sum_s_ += latency_s;
  if (latency_s > latency_max_s_) latency_max_s_ = latency_s;
  live_ = live;
  sensors_ = sensors;
}

void StatusLine::format_calibration(double now_s, const LiveCalibration& cal, const char* made_at,
                                    std::span<char> out) {
  if (out.empty()) return;
  out[0] = '\0';
  std::size_t at = 0;
  const TPoseDetector& detector = cal.detector();
  if (cal.active()) append(out, &at, "cal #%d %s", cal.number(), made_at);
  if (cal.pending()) {
    if (cal.active()) append(out, &at, ", ");
    const double left = cal.countdown_left_s(now_s);
    if (left > 0.0) {
      append(out, &at, "calibrating in %.1f s", left);
    } else if (detector.state() == TPoseState::kHolding) {
      append(out, &at, "holding T-pose %3.0f%%", 100.0 * detector.hold_progress());
    } else {
      append_waiting_for_tpose(out, &at, "calibrating: ", detector, cal.sensor_set());
    }
  } else if (cal.active()) {
    if (cal.failure().rejection != TPoseRejection::kNone) {
      append(out, &at, ", request failed (");
      append_check(out, &at, cal.failure(), cal.sensor_set());
      append(out, &at, ")");
    }
  } else if (detector.state() == TPoseState::kHolding) {
    append(out, &at, "holding T-pose %3.0f%%", 100.0 * detector.hold_progress());
  } else {
    append_waiting_for_tpose(out, &at, "", detector, cal.sensor_set());
  }
}

void StatusLine::maybe_draw(double now_s, hal::SourceState state, const LiveCalibration& cal, const RunCounters& c) {
  if (!enabled_) return;
  if (last_draw_s_ < 0.0) last_draw_s_ = now_s;
  const double elapsed = now_s - last_draw_s_;
  if (elapsed < kPeriodS) return;
  if (cal.number() != shown_number_) {  // once per calibration: its wall-clock time
    shown_number_ = cal.number();
    const std::time_t t = std::time(nullptr);
    std::tm local{};
    if (::localtime_r(&t, &local) == nullptr ||
        std::strftime(made_at_.data(), made_at_.size(), "%H:%M:%S", &local) == 0) {
      made_at_[0] = '\0';
    }
  }
  format_calibration(now_s, cal, made_at_.data(), calibration_);
  // A take that is not growing says so at once (within kPeriodS).
  const char* record = !c.record_failing          ? ""
                       : c.record_errno == ENOSPC ? " DISK FULL"
                       : c.record_errno == EDQUOT ? " DISK QUOTA"
                       : c.record_errno == EFBIG  ? " FILE LIMIT"
                       : c.record_errno == 0      ? " NOT RECORDING"
                                                  : " WRITE ERROR";
  std::snprintf(text_.data(), text_.size(),
                "%-12s %6.1f Hz  latency %5.2f ms (max %5.2f)  live %d/%d  %s  rec %llu%s  vmc %llu",
                hal::describe(state), frames_ / elapsed, frames_ > 0 ? 1e3 * latency_sum_s_ / frames_ : 0.0,
                1e3 * latency_max_s_, live_, sensors_, calibration_.data(), static_cast<unsigned long long>(c.recorded),
                record, static_cast<unsigned long long>(c.streamed));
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
