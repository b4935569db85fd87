#include "sparsecap/core/calibration.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "sparsecap/core/forward_kinematics.h"

namespace sparsecap {
namespace {

using Vec3d = Eigen::Vector3d;
using Quatd = Eigen::Quaterniond;

bool finite(const Vec3& v) { return std::isfinite(v.x()) && std::isfinite(v.y()) && std::isfinite(v.z()); }
bool finite(const Quat& q) { return std::isfinite(q.w()) && finite(q.vec()); }
bool positive_finite(float v) { return std::isfinite(v) && v > 0.0f; }

Quat normalised(const Quat& q) {
  const float n = q.norm();
  return n > 0.0f ? Quat(q.w() / n, q.x() / n, q.y() / n, q.z() / n) : Quat::Identity();
}

Quatd yaw(double psi) { return Quatd(Eigen::AngleAxisd(psi, Vec3d::UnitY())); }

// Angle between two unit quaternions in [0, pi], independent of their signs.
double angle_between(const Quatd& a, const Quatd& b) {
  const double d = std::min(1.0, std::abs(a.dot(b)));
  return 2.0 * std::acos(d);
}

// The database T-pose joints of the sensors, and the readings turned into model axes.
struct FitData {
  int n = 0;
  std::array<Vec3d, kMaxSensors> joint_position{};      // P_i, database size
  std::array<Quatd, kMaxSensors> joint_rotation{};      // Q_i
  std::array<Vec3d, kMaxSensors> sensor_position{};     // A^T p_i, performer size
  std::array<Quatd, kMaxSensors> sensor_rotation{};     // A^T q_i
  Vec3d joint_centroid = Vec3d::Zero();
  double joint_spread_sq = 0.0;                         // sum |P_i - P_mean|^2
  double inv_sigma_t_sq = 1.0;
  double inv_sigma_r_sq = 1.0;
  double known_scale = 0.0;                             // > 0: fixed
  double fallback_scale = 1.0;
};

struct FrameFit {
  double psi = 0.0;
  double scale = 1.0;
  Vec3d translation = Vec3d::Zero();
  double cost = std::numeric_limits<double>::infinity();
};

// For a yaw psi: the closed-form scale and translation and the cost J of calibration.h.
FrameFit fit_for_yaw(const FitData& d, double psi) {
  FrameFit f;
  f.psi = psi;
  const Quatd r = yaw(psi);
  std::array<Vec3d, kMaxSensors> y{};
  Vec3d y_mean = Vec3d::Zero();
  for (int i = 0; i < d.n; ++i) {
    y[static_cast<std::size_t>(i)] = r * d.sensor_position[static_cast<std::size_t>(i)];
    y_mean += y[static_cast<std::size_t>(i)];
  }
  y_mean /= d.n;
  if (d.known_scale > 0.0) {
    f.scale = d.known_scale;
  } else if (d.joint_spread_sq < 0.01 * d.n) {
    f.scale = d.fallback_scale;  // the sensors do not span enough of the body to measure it
  } else {
    double num = 0.0;
    for (int i = 0; i < d.n; ++i) {
      num += (y[static_cast<std::size_t>(i)] - y_mean).dot(d.joint_position[static_cast<std::size_t>(i)] - d.joint_centroid);
    }
    f.scale = num / d.joint_spread_sq;
    if (!(f.scale > 0.0)) return f;  // a mirrored body: never the answer
  }
  f.translation = f.scale * d.joint_centroid - y_mean;
  double cost = 0.0;
  for (int i = 0; i < d.n; ++i) {
    const auto k = static_cast<std::size_t>(i);
    cost += (y[k] + f.translation - f.scale * d.joint_position[k]).squaredNorm() * d.inv_sigma_t_sq;
    const double a = angle_between(r * d.sensor_rotation[k], d.joint_rotation[k]);
    cost += a * a * d.inv_sigma_r_sq;
  }
  f.cost = cost;
  return f;
}

// With psi and b known (a calibration mark): the least-squares scale about the model origin,
// s = sum (y_i + b).P_i / sum |P_i|^2, or the known or fallback scale.
double fit_scale_at_mark(const FitData& d, double psi, const Vec3d& translation) {
  if (d.known_scale > 0.0) return d.known_scale;
  const Quatd r = yaw(psi);
  double num = 0.0, den = 0.0;
  for (int i = 0; i < d.n; ++i) {
    const auto k = static_cast<std::size_t>(i);
    num += (r * d.sensor_position[k] + translation).dot(d.joint_position[k]);
    den += d.joint_position[k].squaredNorm();
  }
  return den > 1e-6 ? num / den : d.fallback_scale;
}

FrameFit fit_frame(const FitData& d) {
  constexpr int kSteps = 360;
  constexpr double kTwoPi = 6.283185307179586;
  const double step = kTwoPi / kSteps;
  FrameFit best;
  for (int k = 0; k < kSteps; ++k) {
    const FrameFit f = fit_for_yaw(d, -kTwoPi / 2 + k * step);
    if (f.cost < best.cost) best = f;
  }
  if (!std::isfinite(best.cost)) return best;
  // Golden-section refinement in the bracket around the best scan point.
  constexpr double kInvPhi = 0.6180339887498949;
  double lo = best.psi - step, hi = best.psi + step;
  double x1 = hi - kInvPhi * (hi - lo), x2 = lo + kInvPhi * (hi - lo);
  FrameFit f1 = fit_for_yaw(d, x1), f2 = fit_for_yaw(d, x2);
  for (int it = 0; it < 60; ++it) {
    if (f1.cost < f2.cost) {
      hi = x2;
      x2 = x1;
      f2 = f1;
      x1 = hi - kInvPhi * (hi - lo);
      f1 = fit_for_yaw(d, x1);
    } else {
      lo = x1;
      x1 = x2;
      f1 = f2;
      x2 = lo + kInvPhi * (hi - lo);
      f2 = fit_for_yaw(d, x2);
    }
  }
  const FrameFit& refined = f1.cost < f2.cost ? f1 : f2;
  if (refined.cost < best.cost) best = refined;
  // Wrap psi into [-pi, pi).
  while (best.psi >= kTwoPi / 2) best.psi -= kTwoPi;
  while (best.psi < -kTwoPi / 2) best.psi += kTwoPi;
  return best;
}

}  // namespace

Result average_tpose_frames(std::span<const TrackerFrame> first, std::span<const TrackerFrame> second,
                            int sensor_count, TPoseSamples* out) {
  if (out == nullptr || sensor_count < 1 || sensor_count > kMaxSensors || first.size() + second.size() == 0) {
    return Result::invalid_argument;
  }
  for (const auto* part : {&first, &second}) {
    for (const TrackerFrame& f : *part) {
      if (f.sensor_count != sensor_count) return Result::invalid_argument;
    }
  }
  TPoseSamples s;
  s.sensor_count = sensor_count;
  s.step_count = static_cast<int>(first.size() + second.size());
  s.start_time_s = first.empty() ? second.front().time_s : first.front().time_s;
  s.end_time_s = second.empty() ? first.back().time_s : second.back().time_s;
  for (int i = 0; i < sensor_count; ++i) {
    const auto k = static_cast<std::size_t>(i);
    int count = 0;
    Vec3d position_sum = Vec3d::Zero();
    Quatd reference = Quatd::Identity();
    Eigen::Vector4d rotation_sum = Eigen::Vector4d::Zero();
    for (const auto* part : {&first, &second}) {
      for (const TrackerFrame& f : *part) {
        const TrackerSample& t = f.samples[k];
        if (!t.tracked) continue;
        const Quatd q = normalised(t.orientation).cast<double>();
        if (count == 0) reference = q;
        const Quatd flipped = q.dot(reference) < 0.0 ? Quatd(-q.w(), -q.x(), -q.y(), -q.z()) : q;
        rotation_sum += Eigen::Vector4d(flipped.w(), flipped.x(), flipped.y(), flipped.z());
        position_sum += t.position.cast<double>();
        ++count;
      }
    }
    TrackerSample& mean = s.mean[k];
    if (count == 0) {
      mean = TrackerSample{};
      continue;
    }
    mean.tracked = count == s.step_count;
    mean.position = (position_sum / count).cast<float>();
    const double norm = rotation_sum.norm();
    mean.orientation = norm > 0.0 ? Quat(static_cast<float>(rotation_sum[0] / norm), static_cast<float>(rotation_sum[1] / norm),
                                         static_cast<float>(rotation_sum[2] / norm), static_cast<float>(rotation_sum[3] / norm))
                                  : Quat::Identity();
    float position_spread = 0.0f, rotation_spread = 0.0f;
    for (const auto* part : {&first, &second}) {
      for (const TrackerFrame& f : *part) {
        const TrackerSample& t = f.samples[k];
        if (!t.tracked) continue;
        position_spread = std::max(position_spread, (t.position - mean.position).norm());
        rotation_spread = std::max(rotation_spread, rotation_angle_between(normalised(t.orientation), mean.orientation));
      }
    }
    s.position_spread_m[k] = position_spread;
    s.rotation_spread_rad[k] = rotation_spread;
  }
  *out = s;
  return Result::ok;
}

SensorSample Calibration::apply(int sensor, const TrackerSample& sample) const {
  const Transform tracker_from_sensor{normalised(sample.orientation), sample.position};
  const Transform model_from_joint =
      model_from_tracker * tracker_from_sensor * sensor_from_joint[static_cast<std::size_t>(sensor)];
  return {model_from_joint.translation / scale, normalised(model_from_joint.rotation)};
}

TrackerSample Calibration::tracker_sample_from_joint(int sensor, const SensorSample& joint) const {
  const Transform model_from_joint{normalised(joint.orientation), joint.position * scale};
  const Transform tracker_from_sensor = model_from_tracker.inverse() * model_from_joint *
                                        sensor_from_joint[static_cast<std::size_t>(sensor)].inverse();
  return {tracker_from_sensor.translation, normalised(tracker_from_sensor.rotation), true};
}

Transform Calibration::performer_from_database(const Transform& database_pose) const {
  return {database_pose.rotation, database_pose.translation * scale};
}

Transform Calibration::tracker_from_database(const Transform& database_pose) const {
  return model_from_tracker.inverse() * performer_from_database(database_pose);
}

bool CalibrationApplyJob::validate() const {
  if (calibration == nullptr || calibration->sensor_count < 1 || calibration->sensor_count > kMaxSensors) return false;
  const auto n = static_cast<std::size_t>(calibration->sensor_count);
  return samples.size() >= n && out_samples.size() >= n;
}

Result CalibrationApplyJob::run() const {
  if (!validate()) return Result::invalid_argument;
  for (int i = 0; i < calibration->sensor_count; ++i) {
    out_samples[static_cast<std::size_t>(i)] = calibration->apply(i, samples[static_cast<std::size_t>(i)]);
  }
  return Result::ok;
}

bool CalibrationJob::validate() const {
  if (skeleton == nullptr || calibration_pose == nullptr || sensor_set == nullptr || tpose == nullptr ||
      out_calibration == nullptr) {
    return false;
  }
  if (calibration_pose->joint_count != skeleton->joint_count() || skeleton->joint_count() < 1) return false;
  const int n = sensor_set->count;
  if (n < 1 || n > kMaxSensors || tpose->sensor_count != n) return false;
  for (int i = 0; i < n; ++i) {
    const auto k = static_cast<std::size_t>(i);
    const JointIndex j = sensor_set->sensors[k].joint;
    if (j < 0 || j >= skeleton->joint_count()) return false;
    const TrackerSample& m = tpose->mean[k];
    if (!m.tracked || !finite(m.position) || !finite(m.orientation) || !(m.orientation.norm() > 0.5f)) return false;
  }
  const CalibrationOptions& o = options;
  if (!positive_finite(o.offset_translation_rms_m) || !positive_finite(o.offset_rotation_rms_rad) ||
      !positive_finite(o.fallback_scale) || !std::isfinite(o.known_scale) || o.known_scale < 0.0f ||
      !std::isfinite(o.floor_height_m)) {
    return false;
  }
  if (fixed_frame != nullptr && (!std::isfinite(fixed_frame->facing_yaw_rad) || !finite(fixed_frame->translation) ||
                                 !std::isfinite(fixed_frame->scale) || fixed_frame->scale < 0.0f)) {
    return false;
  }
  return true;
}

Result CalibrationJob::run() const {
  if (!validate()) return Result::invalid_argument;
  const int n = sensor_set->count;

  // The database T-pose, optionally standing on the floor.
  std::array<Transform, kMaxJoints> world;
  const ForwardKinematicsJob fk{skeleton, calibration_pose, std::span<Transform>(world.data(), world.size())};
  if (fk.run() != Result::ok) return Result::invalid_argument;
  float shift = 0.0f;
  if (options.place_tpose_on_floor) {
    float lowest = std::numeric_limits<float>::infinity();
    for (JointIndex j = 0; j < skeleton->joint_count(); ++j) {
      const Transform& t = world[static_cast<std::size_t>(j)];
      lowest = std::min(lowest, t.translation.y());
      if (skeleton->has_end_site(j)) lowest = std::min(lowest, end_site_position(*skeleton, j, t).y());
    }
    shift = options.floor_height_m - lowest;
  }
  const JointIndex root = 0;
  const Vec3 root_position = world[static_cast<std::size_t>(root)].translation;
  const Vec3d placement(options.center_tpose_horizontally ? -root_position.x() : 0.0f, shift,
                        options.center_tpose_horizontally ? -root_position.z() : 0.0f);

  FitData d;
  d.n = n;
  const Quatd model_axes_from_is900 = is900_from_model_axes().cast<double>().conjugate();
  for (int i = 0; i < n; ++i) {
    const auto k = static_cast<std::size_t>(i);
    const Transform& joint = world[static_cast<std::size_t>(sensor_set->sensors[k].joint)];
    d.joint_position[k] = joint.translation.cast<double>() + placement;
    d.joint_rotation[k] = normalised(joint.rotation).cast<double>();
    d.sensor_position[k] = model_axes_from_is900 * tpose->mean[k].position.cast<double>();
    d.sensor_rotation[k] = model_axes_from_is900 * normalised(tpose->mean[k].orientation).cast<double>();
    d.joint_centroid += d.joint_position[k];
  }
  d.joint_centroid /= n;
  for (int i = 0; i < n; ++i) d.joint_spread_sq += (d.joint_position[static_cast<std::size_t>(i)] - d.joint_centroid).squaredNorm();
  d.inv_sigma_t_sq = 1.0 / (double{options.offset_translation_rms_m} * options.offset_translation_rms_m);
  d.inv_sigma_r_sq = 1.0 / (double{options.offset_rotation_rms_rad} * options.offset_rotation_rms_rad);
  d.known_scale = options.known_scale;
  d.fallback_scale = options.fallback_scale;

  FrameFit frame;
  if (fixed_frame != nullptr) {
    frame.psi = fixed_frame->facing_yaw_rad;
    frame.scale = fixed_frame->scale;
    frame.translation = fixed_frame->translation.cast<double>();
    if (!(frame.scale > 0.0)) {
      frame.scale = fit_scale_at_mark(d, frame.psi, frame.translation);
      if (!(frame.scale > 0.0) || !std::isfinite(frame.scale)) return Result::invalid_argument;
    }
  } else {
    frame = fit_frame(d);
    if (!std::isfinite(frame.cost) || !(frame.scale > 0.0) || !std::isfinite(frame.scale)) return Result::invalid_argument;
  }

  Calibration c;
  c.sensor_count = n;
  c.facing_yaw_rad = static_cast<float>(frame.psi);
  c.scale = static_cast<float>(frame.scale);
  c.model_from_tracker.rotation = normalised((yaw(frame.psi) * model_axes_from_is900).cast<float>());
  c.model_from_tracker.translation = frame.translation.cast<float>();
  CalibrationQuality q;
  double translation_sq = 0.0, rotation_sq = 0.0;
  for (int i = 0; i < n; ++i) {
    const auto k = static_cast<std::size_t>(i);
    const Transform model_from_sensor =
        c.model_from_tracker * Transform{normalised(tpose->mean[k].orientation), tpose->mean[k].position};
    const Transform model_from_joint{d.joint_rotation[k].cast<float>(), (frame.scale * d.joint_position[k]).cast<float>()};
    Transform& offset = c.sensor_from_joint[k];
    offset = model_from_sensor.inverse() * model_from_joint;
    offset.rotation = normalised(offset.rotation);
    const float t = offset.translation.norm();
    const float a = rotation_angle_between(offset.rotation, Quat::Identity());
    translation_sq += double{t} * t;
    rotation_sq += double{a} * a;
    q.max_offset_translation_m = std::max(q.max_offset_translation_m, t);
    q.max_offset_rotation_rad = std::max(q.max_offset_rotation_rad, a);
    q.position_spread_m = std::max(q.position_spread_m, tpose->position_spread_m[k]);
    q.rotation_spread_rad = std::max(q.rotation_spread_rad, tpose->rotation_spread_rad[k]);
  }
  q.offset_cost = static_cast<float>(translation_sq * d.inv_sigma_t_sq + rotation_sq * d.inv_sigma_r_sq);
  q.rms_offset_translation_m = static_cast<float>(std::sqrt(translation_sq / n));
  q.rms_offset_rotation_rad = static_cast<float>(std::sqrt(rotation_sq / n));

  // Scales implied by single pairs: their disagreement shows offsets, or a pose that is not the T-pose.
  double lowest_pair = std::numeric_limits<double>::infinity(), highest_pair = 0.0;
  for (int i = 0; i < n; ++i) {
    for (int j = i + 1; j < n; ++j) {
      const auto a = static_cast<std::size_t>(i), b = static_cast<std::size_t>(j);
      const double database = (d.joint_position[a] - d.joint_position[b]).norm();
      if (database < 0.3) continue;
      const double implied = (d.sensor_position[a] - d.sensor_position[b]).norm() / database;
      lowest_pair = std::min(lowest_pair, implied);
      highest_pair = std::max(highest_pair, implied);
      ++q.scale_pairs;
    }
  }
  q.scale_spread = q.scale_pairs >= 2 ? static_cast<float>((highest_pair - lowest_pair) / frame.scale) : 0.0f;

  const CalibrationThresholds& th = thresholds;
  if (!(q.position_spread_m <= th.max_position_spread_m)) {
    q.failure = "the sensors moved during the T-pose window (position spread)";
  } else if (!(q.rotation_spread_rad <= th.max_rotation_spread_rad)) {
    q.failure = "the sensors turned during the T-pose window (rotation spread)";
  } else if (!(c.scale >= th.min_scale && c.scale <= th.max_scale)) {
    q.failure = "the body scale is implausible";
  } else if (!(q.scale_spread <= th.max_scale_spread)) {
    q.failure = "sensor pairs disagree on the body scale";
  } else if (!(q.max_offset_translation_m <= th.max_offset_translation_m)) {
    q.failure = "a sensor lies too far from its joint in the T-pose (mounting offset too large)";
  } else if (!(q.max_offset_rotation_rad <= th.max_offset_rotation_rad)) {
    q.failure = "a sensor is turned too far from its joint in the T-pose (mounting rotation too large)";
  }
  q.passed = q.failure[0] == '\0';

  *out_calibration = c;
  if (out_quality != nullptr) *out_quality = q;
  return Result::ok;
}

}  // namespace sparsecap
