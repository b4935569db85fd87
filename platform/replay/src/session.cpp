#include "sparsecap/replay/session.h"

#include "sparsecap/platform/session_start.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <vector>

namespace sparsecap::replay {

std::optional<CalibratedSession> calibrate_session(const BlobView& blob, const std::vector<TrackerFrame>& frames,
                                                   std::string* out_error, const TPoseDetectorOptions& options,
                                                   const CalibrationTiming& timing) {
  auto fail = [&](const std::string& why) -> std::optional<CalibratedSession> {
    if (out_error != nullptr) *out_error = why;
    return std::nullopt;
  };
  platform::CalibrationStart start;
  if (const std::string why = platform::start_calibration(blob, options, &start); !why.empty()) return fail(why);
  TPoseDetector& detector = *start.detector;
  const SensorSet& set = start.set;
  const bool on_demand = std::isfinite(timing.calibrate_at_s);
  if (on_demand && detector.request_calibration(timing.calibrate_at_s, timing.arms_down_at_s) != Result::ok) {
    return fail("the calibration time is not a finite number");
  }
  CalibratedSession session;
  for (const TrackerFrame& frame : frames) {
    if (frame.sensor_count != set.count) return fail("a recording step does not hold one sample per sensor");
    (void)detector.feed(frame.time_s, {frame.samples.data(), static_cast<std::size_t>(frame.sensor_count)});
    if (detector.state() == TPoseState::kCalibrated) {
      session.calibrated_at_s = frame.time_s;
      break;
    }
  }
  if (detector.state() != TPoseState::kCalibrated) {
    std::array<char, 256> why{};
    (void)format_check(detector.best_check(), set, why);
    if (on_demand) {
      char when[96];
      std::snprintf(when, sizeof when,
                    "no still T-pose between %.2f s and %.2f s (best window: ", timing.calibrate_at_s,
                    timing.calibrate_at_s + options.on_demand_wait_s);
      return fail(std::string(when) + why.data() + ")");
    }
    return fail(std::string("no T-pose hold found in the recording (best window: ") + why.data() + ")");
  }
  session.calibration = detector.calibration();
  session.calibration_pose_index = detector.calibration_pose_index();
  session.quality = detector.quality();
  session.frames.reserve(frames.size());
  for (const TrackerFrame& frame : frames) {
    SensorFrame out;
    if (frame.sensor_count != set.count || session.calibration.apply(frame, &out) != Result::ok) {
      return fail("a recording step does not hold one sample per sensor");
    }
    session.frames.push_back(out);
  }
  return session;
}

}  // namespace sparsecap::replay
