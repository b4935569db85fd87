#include "sparsecap/core/tpose_detector.h"

#include <algorithm>
#include <cmath>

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
  }
  return "unknown";
}

Result TPoseDetector::init(const Skeleton* skeleton, const Pose* calibration_pose, const SensorSet* sensor_set,
                           const TPoseDetectorOptions& options) {
  sensor_set_ = nullptr;
  alternatives_ = {};
  if (skeleton == nullptr || calibration_pose == nullptr || sensor_set == nullptr) return Result::invalid_argument;
  if (calibration_pose->joint_count != skeleton->joint_count() || skeleton->joint_count() < 1) return Result::invalid_argument;
  if (sensor_set->count < 1 || sensor_set->count > kMaxSensors) return Result::invalid_argument;
  for (int i = 0; i < sensor_set->count; ++i) {
    const JointIndex j = sensor_set->sensors[static_cast<std::size_t>(i)].joint;
    if (j < 0 || j >= skeleton->joint_count()) return Result::invalid_argument;
  }
  const TPoseDetectorOptions& o = options;
  if (!positive_finite(o.hold_s) || !positive_finite(o.max_position_spread_m) || !positive_finite(o.max_rotation_spread_rad) ||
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
}

void TPoseDetector::hold_spans(std::span<const TrackerFrame>* first, std::span<const TrackerFrame>* second) const {
  const int start = (head_ - hold_ + kTPoseMaxFrames) % kTPoseMaxFrames;
  const TrackerFrame* base = ring_.data();
  if (start + hold_ <= kTPoseMaxFrames) {
    *first = {base + start, static_cast<std::size_t>(hold_)};
    *second = {};
  } else {
    *first = {base + start, static_cast<std::size_t>(kTPoseMaxFrames - start)};
    *second = {base, static_cast<std::size_t>(head_)};
  }
}

TPoseRejection TPoseDetector::check_geometry(const TPoseSamples& w) const {
  const Vec3& pelvis = w.mean[0].position;
  const float pelvis_h = height(pelvis);
  float feet_h = 0.0f;
  int feet = 0;
  for (const int a : {lankle_, rankle_}) {
    if (a < 0) continue;
    const float h = height(w.mean[static_cast<std::size_t>(a)].position);
    if (pelvis_h - h < 0.5f * pelvis_height_) return TPoseRejection::kNotStanding;
    feet_h += h;
    ++feet;
  }
  if (feet > 0) feet_h /= static_cast<float>(feet);
  if (lhand_ < 0 || rhand_ < 0) return TPoseRejection::kNone;

  const Vec3& l = w.mean[static_cast<std::size_t>(lhand_)].position;
  const Vec3& r = w.mean[static_cast<std::size_t>(rhand_)].position;
  const float span = (horizontal(l) - horizontal(r)).norm();
  if (!(span > 1e-3f)) return TPoseRejection::kArmsNotSpread;
  const float hands_h = 0.5f * (height(l) + height(r));
  if (std::abs(height(l) - height(r)) > options_.max_hand_level_difference * span) return TPoseRejection::kHandsNotLevel;
  const float base = feet > 0 ? feet_h : pelvis_h;
  if (!(hands_h - base > 0.0f)) return TPoseRejection::kHandsNotAtShoulders;
  if (std::abs(span / (hands_h - base) / span_ratio_ - 1.0f) > options_.span_ratio_tolerance) {
    return TPoseRejection::kArmsNotSpread;
  }
  if (feet > 0 && std::abs((hands_h - feet_h) / (pelvis_h - feet_h) / hand_height_ratio_ - 1.0f) > options_.hand_height_tolerance) {
    return TPoseRejection::kHandsNotAtShoulders;
  }
  const Eigen::Vector2f middle = 0.5f * (horizontal(l) + horizontal(r));
  if ((horizontal(pelvis) - middle).norm() > options_.max_pelvis_off_centre * span) return TPoseRejection::kPelvisOffCentre;
  return TPoseRejection::kNone;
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
  bool all_tracked = true;
  for (int i = 0; i < n; ++i) {
    const TrackerSample& s = samples[static_cast<std::size_t>(i)];
    slot.samples[static_cast<std::size_t>(i)] = s;
    all_tracked = all_tracked && s.tracked && std::isfinite(s.position.norm()) && std::isfinite(s.orientation.norm()) &&
                  s.orientation.norm() > 0.5f;
  }
  head_ = (head_ + 1) % kTPoseMaxFrames;
  count_ = std::min(count_ + 1, kTPoseMaxFrames);

  const auto wait = [&](TPoseRejection why, int keep) {
    state_ = TPoseState::kWaiting;
    rejection_ = why;
    progress_ = 0.0f;
    hold_ = keep;
    return Result::ok;
  };
  if (!all_tracked) return wait(TPoseRejection::kNotTracked, 0);

  hold_ = std::min(hold_ + 1, count_);
  std::span<const TrackerFrame> first, second;
  TPoseSamples window;
  hold_spans(&first, &second);
  if (average_tpose_frames(first, second, n, &window) != Result::ok) return wait(TPoseRejection::kNotTracked, 0);
  bool still = true;
  for (int i = 0; i < n; ++i) {
    still = still && window.position_spread_m[static_cast<std::size_t>(i)] <= options_.max_position_spread_m &&
            window.rotation_spread_rad[static_cast<std::size_t>(i)] <= options_.max_rotation_spread_rad;
  }
  if (!still) {
    // The current step may begin the next hold.
    hold_ = 1;
    hold_spans(&first, &second);
    const bool pose_ok = average_tpose_frames(first, second, n, &window) == Result::ok &&
                         check_geometry(window) == TPoseRejection::kNone;
    return wait(TPoseRejection::kMoving, pose_ok ? 1 : 0);
  }
  const double held = window.end_time_s - window.start_time_s;
  const TPoseRejection geometry = check_geometry(window);
  if (geometry != TPoseRejection::kNone) {
    if (!options_.use_arms_down_hold || !is_arms_down(window)) return wait(geometry, 0);
    // Still with the arms down: the window keeps growing; remember it once it is long enough.
    if (held >= options_.hold_s || hold_ >= kTPoseMaxFrames) {
      arms_down_ = window;
      has_arms_down_ = true;
    }
    return wait(TPoseRejection::kArmsDown, hold_);
  }

  state_ = TPoseState::kHolding;
  rejection_ = TPoseRejection::kNone;
  progress_ = static_cast<float>(std::min(1.0, held / options_.hold_s));
  if (held < options_.hold_s && hold_ < kTPoseMaxFrames) return Result::ok;

  // The hold is complete: calibrate from it.
  samples_ = window;
  const CalibrationFrame* mark = options_.use_mark ? &options_.mark : nullptr;
  const TPoseSamples* arms_down =
      has_arms_down_ && samples_.start_time_s - arms_down_.end_time_s <= options_.max_arms_down_age_s ? &arms_down_ : nullptr;
  bool found = false;
  for (int i = 0; i <= static_cast<int>(alternatives_.size()); ++i) {
    const Pose* candidate = i == 0 ? calibration_pose_ : &alternatives_[static_cast<std::size_t>(i - 1)];
    Calibration c;
    CalibrationQuality q;
    const CalibrationJob job{skeleton_, candidate, sensor_set_, &samples_, options_.calibration, options_.thresholds,
                             mark, &c, &q, arms_down};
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
  if (!found || !quality_.passed) return wait(TPoseRejection::kCalibrationFailed, 0);
  state_ = TPoseState::kCalibrated;
  progress_ = 1.0f;
  return Result::ok;
}

}  // namespace sparsecap
