#include "sparsecap/core/tpose_detector.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "sparsecap/core/forward_kinematics.h"

namespace sparsecap {
namespace {

bool positive_finite(double v) { return std::isfinite(v) && v > 0.0; }

// Height above the tracker origin (IS-900: Z down) and the horizontal part of a position.
float height(const Vec3& p) { return -p.z(); }
Eigen::Vector2f horizontal(const Vec3& p) { return {p.x(), p.y()}; }

}  // namespace

const char* describe(TPoseRejection rejection) {
  switch (rejection) {
    case TPoseRejection::kNone: return "none";
    case TPoseRejection::kNotTracked: return "a sensor is not tracked";
    case TPoseRejection::kMoving: return "the performer is moving";
    case TPoseRejection::kHandsNotLevel: return "the hands are not level";
    case TPoseRejection::kArmsNotSpread: return "the arms are not spread";
    case TPoseRejection::kHandsNotAtShoulders: return "the hands are not at shoulder height";
    case TPoseRejection::kPelvisOffCentre: return "the pelvis is not between the hands";
    case TPoseRejection::kNotStanding: return "the performer is not standing";
    case TPoseRejection::kCalibrationFailed: return "the calibration of the hold failed its quality checks";
    case TPoseRejection::kArmsDown: return "the arms are down (an arms-down hold, remembered for the calibration)";
    case TPoseRejection::kNoHoldAtRequest: return "no still T-pose was held in the requested time";
  }
  return "unknown";
}

int format_check(const TPoseCheck& check, const SensorSet& set, std::span<char> out) {
  if (out.empty()) return 0;
  const char* what = describe(check.rejection);
  const char* sensor = check.sensor >= 0 && check.sensor < set.count
                           ? set.sensors[static_cast<std::size_t>(check.sensor)].name_view().data()
                           : "";
  int n = 0;
  if (check.detail != nullptr && check.detail[0] != '\0' && check.limit > 0.0f) {
    n = std::snprintf(out.data(), out.size(), "%s: %s: %s%s%.1f %s (limit %.1f %s)", what, check.detail, sensor,
                      sensor[0] != '\0' ? " " : "", static_cast<double>(check.value), check.unit,
                      static_cast<double>(check.limit), check.unit);
  } else if (check.detail != nullptr && check.detail[0] != '\0') {
    n = std::snprintf(out.data(), out.size(), "%s: %s", what, check.detail);
  } else if (check.limit > 0.0f) {
    n = std::snprintf(out.data(), out.size(), "%s: %s%s%.1f %s (limit %.1f %s)", what, sensor,
                      sensor[0] != '\0' ? " " : "", static_cast<double>(check.value), check.unit,
                      static_cast<double>(check.limit), check.unit);
  } else if (sensor[0] != '\0') {
    n = std::snprintf(out.data(), out.size(), "%s: %s", what, sensor);
  } else {
    n = std::snprintf(out.data(), out.size(), "%s", what);
  }
  return std::clamp(n, 0, static_cast<int>(out.size()) - 1);
}

Result TPoseDetector::init(const Skeleton* skeleton, const Pose* calibration_pose, const SensorSet* sensor_set,
                           const TPoseDetectorOptions& options) {
  sensor_set_ = nullptr;
  alternatives_ = {};
  if (skeleton == nullptr || calibration_pose == nullptr || sensor_set == nullptr) return Result::invalid_argument;
  if (calibration_pose->joint_count != skeleton->joint_count() || skeleton->joint_count() < 1)
    return Result::invalid_argument;
  if (sensor_set->count < 1 || sensor_set->count > kMaxSensors) return Result::invalid_argument;
  for (int i = 0; i < sensor_set->count; ++i) {
    const JointIndex j = sensor_set->sensors[static_cast<std::size_t>(i)].joint;
    if (j < 0 || j >= skeleton->joint_count()) return Result::invalid_argument;
  }
  const TPoseDetectorOptions& o = options;
  if (!positive_finite(o.hold_s) || !(o.preferred_hold_s >= o.hold_s) || !std::isfinite(o.preferred_hold_s) ||
      !positive_finite(o.max_window_s) || !positive_finite(o.on_demand_wait_s) ||
      !std::isfinite(o.thresholds.stillness.smoothing_s) || o.thresholds.stillness.smoothing_s < 0.0 ||
      !positive_finite(o.max_hand_level_difference) || !positive_finite(o.span_ratio_tolerance) ||
      !positive_finite(o.hand_height_tolerance) || !positive_finite(o.max_pelvis_off_centre) ||
      !positive_finite(o.max_arms_down_hand_height) || !positive_finite(o.max_arms_down_span) ||
      !positive_finite(o.max_arms_down_age_s)) {
    return Result::invalid_argument;
  }

  std::array<Transform, kMaxJoints> world;
  const ForwardKinematicsJob fk{skeleton, calibration_pose, std::span<Transform>(world.data(), world.size())};
  if (fk.run() != Result::ok) return Result::invalid_argument;
  const auto joint_position = [&](int sensor) -> const Vec3& {
    return world[static_cast<std::size_t>(sensor_set->sensors[static_cast<std::size_t>(sensor)].joint)].translation;
  };

  lhand_ = sensor_set->find("lhand");
  rhand_ = sensor_set->find("rhand");
  lankle_ = sensor_set->find("lankle");
  rankle_ = sensor_set->find("rankle");
  // Database reference values, model frame (Y up).
  const float pelvis_h = joint_position(0).y();
  float feet_h = 0.0f;
  int feet = 0;
  for (const int a : {lankle_, rankle_}) {
    if (a < 0) continue;
    feet_h += joint_position(a).y();
    ++feet;
  }
  if (feet > 0) feet_h /= static_cast<float>(feet);
  pelvis_height_ = feet > 0 ? pelvis_h - feet_h : 0.0f;
  span_ratio_ = 0.0f;
  hand_height_ratio_ = 0.0f;
  if (lhand_ >= 0 && rhand_ >= 0) {
    const Vec3& l = joint_position(lhand_);
    const Vec3& r = joint_position(rhand_);
    const float span = Eigen::Vector2f(l.x() - r.x(), l.z() - r.z()).norm();
    const float hands_h = 0.5f * (l.y() + r.y());
    const float base = feet > 0 ? feet_h : pelvis_h;
    if (!(hands_h - base > 0.0f) || !(span > 0.0f)) return Result::invalid_argument;  // not a T-pose
    span_ratio_ = span / (hands_h - base);
    pelvis_to_hands_ = hands_h - pelvis_h;
    if (feet > 0) {
      if (!(pelvis_height_ > 0.0f)) return Result::invalid_argument;
      hand_height_ratio_ = (hands_h - feet_h) / pelvis_height_;
    }
  }

  skeleton_ = skeleton;
  calibration_pose_ = calibration_pose;
  options_ = options;
  sensor_set_ = sensor_set;
  reset();
  return Result::ok;
}

Result TPoseDetector::set_alternative_poses(std::span<const Pose> poses) {
  if (sensor_set_ == nullptr) return Result::invalid_argument;
  for (const Pose& p : poses) {
    if (p.joint_count != skeleton_->joint_count()) return Result::invalid_argument;
  }
  alternatives_ = poses;
  return Result::ok;
}

void TPoseDetector::reset() {
  pose_index_ = 0;
  head_ = 0;
  count_ = 0;
  hold_ = 0;
  have_time_ = false;
  last_time_s_ = 0.0;
  state_ = TPoseState::kWaiting;
  rejection_ = TPoseRejection::kNone;
  progress_ = 0.0f;
  samples_ = TPoseSamples{};
  arms_down_ = TPoseSamples{};
  has_arms_down_ = false;
  calibration_ = Calibration{};
  quality_ = CalibrationQuality{};
  last_check_ = TPoseCheck{};
  best_check_ = TPoseCheck{};
  requested_ = false;
  request_time_s_ = 0.0;
  request_arms_down_s_ = std::numeric_limits<double>::quiet_NaN();
}

Result TPoseDetector::request_calibration(double at_time_s, double arms_down_at_s) {
  if (sensor_set_ == nullptr || !std::isfinite(at_time_s)) return Result::invalid_argument;
  reset();
  requested_ = true;
  request_time_s_ = at_time_s;
  request_arms_down_s_ = arms_down_at_s;
  return Result::ok;
}

void TPoseDetector::hold_spans(std::span<const TrackerFrame>* first, std::span<const TrackerFrame>* second) const {
  window_spans(0, hold_, first, second);
}

void TPoseDetector::window_spans(int skip_newest, int count, std::span<const TrackerFrame>* first,
                                 std::span<const TrackerFrame>* second) const {
  const int end = (head_ - skip_newest + kTPoseMaxFrames) % kTPoseMaxFrames;  // one past the window's newest
  const int start = (end - count + kTPoseMaxFrames) % kTPoseMaxFrames;
  const TrackerFrame* base = ring_.data();
  if (start + count <= kTPoseMaxFrames) {
    *first = {base + start, static_cast<std::size_t>(count)};
    *second = {};
  } else {
    *first = {base + start, static_cast<std::size_t>(kTPoseMaxFrames - start)};
    *second = {base, static_cast<std::size_t>(end)};
  }
}

TPoseCheck TPoseDetector::check_geometry(const TPoseSamples& w) const {
  // Stages 3..7, in the order of the checks (TPoseCheck::stage).
  const auto fail = [](TPoseRejection why, int stage, int sensor, float value, float limit, const char* unit) {
    TPoseCheck c;
    c.rejection = why;
    c.stage = stage;
    c.sensor = sensor;
    c.value = value;
    c.limit = limit;
    c.unit = unit;
    return c;
  };
  const Vec3& pelvis = w.mean[0].position;
  const float pelvis_h = height(pelvis);
  float feet_h = 0.0f;
  int feet = 0;
  for (const int a : {lankle_, rankle_}) {
    if (a < 0) continue;
    const float h = height(w.mean[static_cast<std::size_t>(a)].position);
    if (pelvis_h - h < 0.5f * pelvis_height_) {
      return fail(TPoseRejection::kNotStanding, 3, a, 100.0f * (pelvis_h - h), 100.0f * 0.5f * pelvis_height_,
                  "cm below the pelvis, at least");
    }
    feet_h += h;
    ++feet;
  }
  if (feet > 0) feet_h /= static_cast<float>(feet);
  if (lhand_ < 0 || rhand_ < 0) return TPoseCheck{};

  const Vec3& l = w.mean[static_cast<std::size_t>(lhand_)].position;
  const Vec3& r = w.mean[static_cast<std::size_t>(rhand_)].position;
  const float span = (horizontal(l) - horizontal(r)).norm();
  if (!(span > 1e-3f)) return fail(TPoseRejection::kArmsNotSpread, 5, -1, 0.0f, 0.0f, "");
  const float hands_h = 0.5f * (height(l) + height(r));
  const float level = std::abs(height(l) - height(r));
  if (level > options_.max_hand_level_difference * span) {
    return fail(TPoseRejection::kHandsNotLevel, 4, height(l) > height(r) ? lhand_ : rhand_, 100.0f * level,
                100.0f * options_.max_hand_level_difference * span, "cm above the other hand");
  }
  const float base = feet > 0 ? feet_h : pelvis_h;
  if (!(hands_h - base > 0.0f)) return fail(TPoseRejection::kHandsNotAtShoulders, 6, -1, 0.0f, 0.0f, "");
  const float spread = std::abs(span / (hands_h - base) / span_ratio_ - 1.0f);
  if (spread > options_.span_ratio_tolerance) {
    return fail(TPoseRejection::kArmsNotSpread, 5, -1, 100.0f * spread, 100.0f * options_.span_ratio_tolerance,
                "% from the database's span");
  }
  if (feet > 0) {
    const float off = std::abs((hands_h - feet_h) / (pelvis_h - feet_h) / hand_height_ratio_ - 1.0f);
    if (off > options_.hand_height_tolerance) {
      return fail(TPoseRejection::kHandsNotAtShoulders, 6, -1, 100.0f * off, 100.0f * options_.hand_height_tolerance,
                  "% from the database's hand height");
    }
  }
  const Eigen::Vector2f middle = 0.5f * (horizontal(l) + horizontal(r));
  const float centre = (horizontal(pelvis) - middle).norm();
  if (centre > options_.max_pelvis_off_centre * span) {
    return fail(TPoseRejection::kPelvisOffCentre, 7, 0, 100.0f * centre, 100.0f * options_.max_pelvis_off_centre * span,
                "cm from the hands' midpoint");
  }
  return TPoseCheck{};
}

TPoseCheck TPoseDetector::check_stillness(const TPoseSamples& w) const {
  TPoseCheck worst;
  float worst_ratio = 0.0f;
  const StillnessLimits& limits = options_.thresholds.stillness;
  for (int i = 0; i < w.sensor_count; ++i) {
    const auto k = static_cast<std::size_t>(i);
    const bool hand = i == lhand_ || i == rhand_;
    const float position_limit = position_spread_limit(limits, w, i, hand);
    const float rotation_limit = rotation_spread_limit(limits, w, i);
    const struct {
      float value, limit, scale;
      const char* unit;
    } measures[] = {
        {w.position_spread_m[k], position_limit, 100.0f, "cm of drift"},
        {w.rotation_spread_rad[k], rotation_limit, radians_to_degrees(1.0f), "deg of turn"},
        {w.position_noise_m[k], limits.max_position_noise_m, 100.0f, "cm of noise"},
        {w.rotation_noise_rad[k], limits.max_rotation_noise_rad, radians_to_degrees(1.0f), "deg of noise"},
    };
    for (const auto& m : measures) {
      const float ratio = m.value / m.limit;  // NaN (a broken sample) counts as beyond
      if (ratio <= 1.0f || (worst.rejection != TPoseRejection::kNone && ratio <= worst_ratio)) continue;
      worst.rejection = TPoseRejection::kMoving;
      worst.stage = 2;
      worst.sensor = i;
      worst.value = m.value * m.scale;
      worst.limit = m.limit * m.scale;
      worst.unit = m.unit;
      worst_ratio = std::isfinite(ratio) ? ratio : std::numeric_limits<float>::max();
    }
  }
  return worst;
}

void TPoseDetector::note_check(const TPoseCheck& check) {
  last_check_ = check;
  if (check.rejection == TPoseRejection::kNone) return;
  const auto ratio = [](const TPoseCheck& c) { return c.limit > 0.0f ? c.value / c.limit : 1.0f; };
  if (best_check_.rejection == TPoseRejection::kNone || check.stage > best_check_.stage ||
      (check.stage == best_check_.stage && ratio(check) < ratio(best_check_))) {
    best_check_ = check;
  }
}

bool TPoseDetector::is_arms_down(const TPoseSamples& w) const {
  if (lhand_ < 0 || rhand_ < 0) return false;
  const Vec3& l = w.mean[static_cast<std::size_t>(lhand_)].position;
  const Vec3& r = w.mean[static_cast<std::size_t>(rhand_)].position;
  const float span = (horizontal(l) - horizontal(r)).norm();
  const float hands_h = 0.5f * (height(l) + height(r));
  const float pelvis_h = height(w.mean[0].position);
  float feet_h = 0.0f;
  int feet = 0;
  for (const int a : {lankle_, rankle_}) {
    if (a < 0) continue;
    feet_h += height(w.mean[static_cast<std::size_t>(a)].position);
    ++feet;
  }
  if (feet == 0) return hands_h <= pelvis_h && span <= pelvis_to_hands_;
  feet_h /= static_cast<float>(feet);
  const float leg = pelvis_h - feet_h;
  return leg > 0.0f && (hands_h - feet_h) / leg <= options_.max_arms_down_hand_height &&
         span / leg <= options_.max_arms_down_span;
}

Result TPoseDetector::feed(double time_s, std::span<const TrackerSample> samples) {
  if (sensor_set_ == nullptr) return Result::invalid_argument;
  const int n = sensor_set_->count;
  if (samples.size() < static_cast<std::size_t>(n) || !std::isfinite(time_s) || (have_time_ && time_s < last_time_s_)) {
    return Result::invalid_argument;
  }
  if (state_ == TPoseState::kCalibrated) return Result::ok;
  have_time_ = true;
  last_time_s_ = time_s;

  TrackerFrame& slot = ring_[static_cast<std::size_t>(head_)];
  slot.time_s = time_s;
  slot.sensor_count = n;
  int untracked = -1;
  for (int i = 0; i < n; ++i) {
    const TrackerSample& s = samples[static_cast<std::size_t>(i)];
    slot.samples[static_cast<std::size_t>(i)] = s;
    const bool usable = s.tracked && std::isfinite(s.position.norm()) && std::isfinite(s.orientation.norm()) &&
                        s.orientation.norm() > 0.5f;
    if (!usable && untracked < 0) untracked = i;
  }
  head_ = (head_ + 1) % kTPoseMaxFrames;
  count_ = std::min(count_ + 1, kTPoseMaxFrames);

  const auto wait = [&](const TPoseCheck& why, int keep) { return reject(why, keep, time_s); };

  if (untracked >= 0) {
    TPoseCheck c;
    c.rejection = TPoseRejection::kNotTracked;
    c.stage = 1;
    c.sensor = untracked;
    return wait(c, 0);
  }

  hold_ = std::min(hold_ + 1, count_);
  std::span<const TrackerFrame> first, second;
  TPoseSamples window;
  // A hold averages at most its newest max_window_s.
  const auto oldest_time = [&] {
    return ring_[static_cast<std::size_t>((head_ - hold_ + kTPoseMaxFrames) % kTPoseMaxFrames)].time_s;
  };
  while (hold_ > 1 && time_s - oldest_time() > options_.max_window_s) --hold_;
  const double smoothing = options_.thresholds.stillness.smoothing_s;
  hold_spans(&first, &second);
  if (average_tpose_frames(first, second, n, &window, smoothing) != Result::ok) {
    TPoseCheck c;
    c.rejection = TPoseRejection::kNotTracked;
    c.stage = 1;
    return wait(c, 0);
  }
  const TPoseCheck stillness = check_stillness(window);
  if (stillness.rejection != TPoseRejection::kNone) {
    // The hold broke. A T-pose held for at least hold_s before it is calibrated now, from the
    // window without its newest smoothing_s (where the motion that broke it began).
    if (state_ == TPoseState::kHolding && hold_ > 2) {
      int tail = 1;  // the step that broke it
      while (tail < hold_ - 1 &&
             ring_[static_cast<std::size_t>((head_ - 2 + kTPoseMaxFrames) % kTPoseMaxFrames)].time_s -
                     ring_[static_cast<std::size_t>((head_ - tail - 1 + kTPoseMaxFrames) % kTPoseMaxFrames)].time_s <
                 smoothing) {
        ++tail;
      }
      TPoseSamples before;
      window_spans(tail, hold_ - tail, &first, &second);
      if (average_tpose_frames(first, second, n, &before, smoothing) == Result::ok &&
          before.end_time_s - before.start_time_s >= options_.hold_s &&
          (!requested_ || before.end_time_s >= request_time_s_)) {
        hold_ = 0;
        return calibrate_from(before, time_s);
      }
    }
    // The newest smoothing_s of it may begin the next hold (a still start, in The newest smoothing_s of it may begin
    // the next hold (a still start, in the shape of a T-pose); otherwise the next hold starts from scratch.
    int keep = 1;
    while (keep < hold_ &&
           time_s - ring_[static_cast<std::size_t>((head_ - keep - 1 + kTPoseMaxFrames) % kTPoseMaxFrames)].time_s <=
               smoothing)
      ++keep;
    hold_ = keep;
    hold_spans(&first, &second);
    const bool restart = average_tpose_frames(first, second, n, &window, smoothing) == Result::ok &&
                         check_stillness(window).rejection == TPoseRejection::kNone &&
                         check_geometry(window).rejection == TPoseRejection::kNone;
    return wait(stillness, restart ? keep : 0);
  }
  const double held = window.end_time_s - window.start_time_s;
  const TPoseCheck geometry = check_geometry(window);
  if (geometry.rejection != TPoseRejection::kNone) {
    if (!options_.use_arms_down_hold || !is_arms_down(window)) return wait(geometry, 0);
    // Still with the arms down: the window keeps growing; remember it once it is long enough
    // (and, on demand with an arms-down time, only when it holds that time).
    const bool wanted = !std::isfinite(request_arms_down_s_) ||
                        (window.start_time_s <= request_arms_down_s_ && request_arms_down_s_ <= window.end_time_s);
    if ((held >= options_.hold_s || hold_ >= kTPoseMaxFrames) && wanted) {
      arms_down_ = window;
      has_arms_down_ = true;
    }
    state_ = TPoseState::kWaiting;
    rejection_ = TPoseRejection::kArmsDown;
    last_check_ = TPoseCheck{TPoseRejection::kArmsDown};
    progress_ = 0.0f;
    return Result::ok;
  }

  state_ = TPoseState::kHolding;
  rejection_ = TPoseRejection::kNone;
  last_check_ = TPoseCheck{};
  progress_ = static_cast<float>(std::min(1.0, held / options_.preferred_hold_s));
  // On demand: the window at the requested time, as soon as it is long enough. Hands-free: a
  // hold is taken when it reaches preferred_hold_s (the longer the window, the more of the
  // sway it averages out), or when it breaks after hold_s (above).
  const double needed = requested_ ? options_.hold_s : options_.preferred_hold_s;
  if (held < needed && hold_ < kTPoseMaxFrames) return Result::ok;
  if (requested_ && time_s < request_time_s_) return Result::ok;  // on demand: not yet
  return calibrate_from(window, time_s);
}

Result TPoseDetector::reject(const TPoseCheck& why, int keep, double time_s) {
  state_ = TPoseState::kWaiting;
  rejection_ = why.rejection;
  note_check(why);
  progress_ = 0.0f;
  hold_ = keep;
  if (requested_ && time_s > request_time_s_ + options_.on_demand_wait_s) {
    // The on-demand calibration found no hold in its time: back to hands-free holds.
    requested_ = false;
    rejection_ = TPoseRejection::kNoHoldAtRequest;
    last_check_.rejection = TPoseRejection::kNoHoldAtRequest;
  }
  return Result::ok;
}

Result TPoseDetector::calibrate_from(const TPoseSamples& window, double time_s) {
  const auto wait = [&](const TPoseCheck& why) { return reject(why, 0, time_s); };

  samples_ = window;
  const CalibrationFrame* mark = options_.use_mark ? &options_.mark : nullptr;
  const TPoseSamples* arms_down =
      has_arms_down_ && samples_.start_time_s - arms_down_.end_time_s <= options_.max_arms_down_age_s ? &arms_down_
                                                                                                      : nullptr;
  bool found = false;
  for (int i = 0; i <= static_cast<int>(alternatives_.size()); ++i) {
    const Pose* candidate = i == 0 ? calibration_pose_ : &alternatives_[static_cast<std::size_t>(i - 1)];
    Calibration c;
    CalibrationQuality q;
    const CalibrationJob job{skeleton_,           candidate, sensor_set_, &samples_, options_.calibration,
                             options_.thresholds, mark,      &c,          &q,        arms_down};
    if (job.run() != Result::ok) continue;
    // A passing calibration beats a failing one; among equals the smaller offsets win.
    const bool better = !found || (q.passed && !quality_.passed) ||
                        (q.passed == quality_.passed && q.offset_cost < quality_.offset_cost);
    if (better) {
      calibration_ = c;
      quality_ = q;
      pose_index_ = i;
      found = true;
    }
  }
  if (!found || !quality_.passed) {
    TPoseCheck c;
    c.rejection = TPoseRejection::kCalibrationFailed;
    c.stage = 8;
    c.detail = found ? quality_.failure : "the calibration could not be solved";
    if (found) {
      c.sensor = quality_.failure_sensor;
      c.value = quality_.failure_value;
      c.limit = quality_.failure_limit;
      c.unit = quality_.failure_unit;
    }
    return wait(c);
  }
  state_ = TPoseState::kCalibrated;
  requested_ = false;
  progress_ = 1.0f;
  return Result::ok;
}

}  // namespace sparsecap
