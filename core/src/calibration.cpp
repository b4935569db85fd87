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
  // Shoulder pivots from the arms-down hold (measure_pivots); none without one.
  int pivot_count = 0;
  std::array<Vec3d, 2> pivot_position{};                // A^T c_k, performer size
  std::array<Vec3d, 2> pivot_axis{};                    // A^T a_k, unit
  std::array<Vec3d, 2> pivot_joint{};                   // S_k, database size
  double inv_sigma_p_sq = 0.0;
};

// The weight of pivot k at yaw r: (I - a a^T) / sigma_p^2, blind along the swing axis.
Eigen::Matrix3d pivot_weight(const FitData& d, const Quatd& r, int k) {
  const Vec3d a = r * d.pivot_axis[static_cast<std::size_t>(k)];
  return (Eigen::Matrix3d::Identity() - a * a.transpose()) * d.inv_sigma_p_sq;
}

// sum_k r_k^T W_k r_k over the pivots, r_k = R c_k + b - s S_k.
double pivot_cost(const FitData& d, const Quatd& r, const Vec3d& translation, double scale) {
  double cost = 0.0;
  for (int k = 0; k < d.pivot_count; ++k) {
    const auto i = static_cast<std::size_t>(k);
    const Vec3d residual = r * d.pivot_position[i] + translation - scale * d.pivot_joint[i];
    cost += residual.dot(pivot_weight(d, r, k) * residual);
  }
  return cost;
}

// The normal equations of sum_i (y_i + b - s P_i)^T W_i (y_i + b - s P_i) over the sensors
// (W = I / sigma_t^2) and the pivots, for the unknowns b and s.
struct WeightedSums {
  Eigen::Matrix3d w = Eigen::Matrix3d::Zero();  // sum W
  Vec3d wp = Vec3d::Zero();                     // sum W P
  Vec3d wy = Vec3d::Zero();                     // sum W y
  double pwp = 0.0;                             // sum P.W P
  double pwy = 0.0;                             // sum P.W y

  void add(const Vec3d& y, const Vec3d& p, const Eigen::Matrix3d& weight) {
    w += weight;
    wp += weight * p;
    wy += weight * y;
    pwp += p.dot(weight * p);
    pwy += p.dot(weight * y);
  }
};

WeightedSums weighted_sums(const FitData& d, const Quatd& r, const std::array<Vec3d, kMaxSensors>& y) {
  WeightedSums sums;
  const Eigen::Matrix3d sensor_weight = Eigen::Matrix3d::Identity() * d.inv_sigma_t_sq;
  for (int i = 0; i < d.n; ++i) {
    const auto k = static_cast<std::size_t>(i);
    sums.add(y[k], d.joint_position[k], sensor_weight);
  }
  for (int k = 0; k < d.pivot_count; ++k) {
    const auto i = static_cast<std::size_t>(k);
    sums.add(r * d.pivot_position[i], d.pivot_joint[i], pivot_weight(d, r, k));
  }
  return sums;
}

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
  if (d.pivot_count > 0) {
    // Weighted least squares over the sensors and the pivots: b for a given s, or b and s.
    const WeightedSums sums = weighted_sums(d, r, y);
    if (d.known_scale > 0.0 || d.joint_spread_sq < 0.01 * d.n) {
      f.scale = d.known_scale > 0.0 ? d.known_scale : d.fallback_scale;
      f.translation = sums.w.ldlt().solve(f.scale * sums.wp - sums.wy);
    } else {
      Eigen::Matrix4d m;
      m.topLeftCorner<3, 3>() = sums.w;
      m.topRightCorner<3, 1>() = -sums.wp;
      m.bottomLeftCorner<1, 3>() = -sums.wp.transpose();
      m(3, 3) = sums.pwp;
      Eigen::Vector4d v;
      v << -sums.wy, sums.pwy;
      const Eigen::Vector4d x = m.fullPivLu().solve(v);
      f.scale = x[3];
      if (!(f.scale > 0.0) || !std::isfinite(f.scale)) return f;
      f.translation = x.head<3>();
    }
  } else if (d.known_scale > 0.0) {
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
  if (d.pivot_count == 0) f.translation = f.scale * d.joint_centroid - y_mean;
  double cost = pivot_cost(d, r, f.translation, f.scale);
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
  if (d.pivot_count > 0) {
    // The same weighted fit as fit_for_yaw with b fixed: s = sum P.W (y + b) / sum P.W P.
    std::array<Vec3d, kMaxSensors> y{};
    for (int i = 0; i < d.n; ++i) y[static_cast<std::size_t>(i)] = r * d.sensor_position[static_cast<std::size_t>(i)];
    const WeightedSums sums = weighted_sums(d, r, y);
    return sums.pwp > 1e-9 ? (sums.pwy + sums.wp.dot(translation)) / sums.pwp : d.fallback_scale;
  }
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

// What measure_pivots found, for CalibrationQuality.
struct PivotReport {
  const char* note = "";
  float min_swing_rad = 0.0f;
  float max_axis_residual_m = 0.0f;
};

// The shoulder pivots from the arms-down hold into d (pivot_count 0 and a note when the hold is
// unusable). Per hand sensor: R = q_A q_T^-1 is the arm's turn between the holds and the pivot c
// solves (I - R) c = p_A - R p_T, fixed along the swing axis a by a.c = a.p_T (the pivot's
// position along a is not observable; its weight ignores it).
PivotReport measure_pivots(const CalibrationJob& job, const std::array<Transform, kMaxJoints>& world, const Vec3d& placement,
                           const Quatd& model_axes_from_is900, FitData* d) {
  PivotReport report;
  const TPoseSamples& t = *job.tpose;
  const TPoseSamples& a = *job.arms_down;
  const CalibrationThresholds& th = job.thresholds;
  const SensorSet& set = *job.sensor_set;
  const int hands[2] = {set.find("lhand"), set.find("rhand")};
  const auto is_hand = [&](int i) { return i == hands[0] || i == hands[1]; };
  const auto fail = [&](const char* why) {
    d->pivot_count = 0;
    report.note = why;
    return report;
  };
  if (a.sensor_count != t.sensor_count) return fail("the arms-down hold has another sensor count");
  if (hands[0] < 0 && hands[1] < 0) return fail("the sensor set has no hand sensor (lhand, rhand)");
  for (int i = 0; i < t.sensor_count; ++i) {
    const auto k = static_cast<std::size_t>(i);
    const TrackerSample& m = a.mean[k];
    if (!m.tracked || !finite(m.position) || !finite(m.orientation) || !(m.orientation.norm() > 0.5f)) {
      return fail("a sensor was not tracked through the arms-down hold");
    }
    if (!(a.position_spread_m[k] <= th.max_position_spread_m) || !(a.rotation_spread_rad[k] <= th.max_rotation_spread_rad)) {
      return fail("the sensors moved during the arms-down hold");
    }
    if (is_hand(i)) continue;
    if (!((m.position - t.mean[k].position).norm() <= th.max_torso_motion_m) ||
        !(rotation_angle_between(normalised(m.orientation), normalised(t.mean[k].orientation)) <= th.max_torso_turn_rad)) {
      return fail("the body moved or turned between the arms-down hold and the T-pose");
    }
  }
  report.min_swing_rad = std::numeric_limits<float>::infinity();
  for (const int hand : hands) {
    if (hand < 0) continue;
    const auto k = static_cast<std::size_t>(hand);
    const JointIndex forearm = job.skeleton->parent(set.sensors[k].joint);
    const JointIndex shoulder = forearm == kNoJoint ? kNoJoint : job.skeleton->parent(forearm);
    if (shoulder == kNoJoint) return fail("a hand sensor's joint has no shoulder (grandparent joint)");
    const Vec3d p_t = t.mean[k].position.cast<double>(), p_a = a.mean[k].position.cast<double>();
    Quatd turn = normalised(a.mean[k].orientation).cast<double>() * normalised(t.mean[k].orientation).cast<double>().conjugate();
    if (turn.w() < 0.0) turn.coeffs() *= -1.0;
    const double swing = 2.0 * std::acos(std::min(1.0, turn.w()));
    if (!(swing >= th.min_arm_swing_rad)) return fail("an arm swung too little between the arms-down hold and the T-pose");
    const Vec3d axis = turn.vec().normalized();
    const double along = std::abs(axis.dot(p_a - p_t));
    if (!(along <= th.max_pivot_axis_residual_m)) {
      return fail("a hand moved along its swing axis: the arm did not swing rigidly about the shoulder");
    }
    Eigen::Matrix<double, 4, 3> lhs;
    lhs.topRows<3>() = Eigen::Matrix3d::Identity() - turn.toRotationMatrix();
    lhs.row(3) = axis.transpose();
    Eigen::Vector4d rhs;
    rhs << p_a - turn * p_t, axis.dot(p_t);
    const Vec3d pivot = (lhs.transpose() * lhs).ldlt().solve(lhs.transpose() * rhs);
    if (!std::isfinite(pivot.norm())) return fail("a shoulder pivot could not be solved");
    const auto slot = static_cast<std::size_t>(d->pivot_count++);
    d->pivot_position[slot] = model_axes_from_is900 * pivot;
    d->pivot_axis[slot] = model_axes_from_is900 * axis;
    d->pivot_joint[slot] = world[static_cast<std::size_t>(shoulder)].translation.cast<double>() + placement;
    report.min_swing_rad = std::min(report.min_swing_rad, static_cast<float>(swing));
    report.max_axis_residual_m = std::max(report.max_axis_residual_m, static_cast<float>(along));
  }
  d->inv_sigma_p_sq = 1.0 / (double{job.options.pivot_rms_m} * job.options.pivot_rms_m);
  return report;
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
      !positive_finite(o.fallback_scale) || !positive_finite(o.pivot_rms_m) || !std::isfinite(o.known_scale) || o.known_scale < 0.0f ||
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
  const PivotReport measured_pivots =
      arms_down != nullptr ? measure_pivots(*this, world, placement, model_axes_from_is900, &d) : PivotReport{};

  // The shared frame from d: given by the mark (s fitted unless known) or fitted; false when the
  // fit gives no finite, positive scale.
  const auto fit = [&](const FitData& data, FrameFit* out) {
    FrameFit f;
    if (fixed_frame != nullptr) {
      f.psi = fixed_frame->facing_yaw_rad;
      f.scale = fixed_frame->scale;
      f.translation = fixed_frame->translation.cast<double>();
      if (!(f.scale > 0.0)) f.scale = fit_scale_at_mark(data, f.psi, f.translation);
    } else {
      f = fit_frame(data);
      if (!std::isfinite(f.cost)) return false;
    }
    *out = f;
    return f.scale > 0.0 && std::isfinite(f.scale);
  };
  FrameFit frame;
  if (!fit(d, &frame)) return Result::invalid_argument;
  PivotReport pivots = measured_pivots;
  if (d.pivot_count > 0 && d.known_scale <= 0.0 && !(fixed_frame != nullptr && fixed_frame->scale > 0.0)) {
    // The shoulders must tell the same size as the T-pose alone, within what its offsets allow:
    // a swing with bent elbows or a shrug moves the pivots and says otherwise.
    FitData alone = d;
    alone.pivot_count = 0;
    FrameFit plain;
    if (!fit(alone, &plain)) return Result::invalid_argument;
    if (!(std::abs(frame.scale / plain.scale - 1.0) <= thresholds.max_pivot_scale_disagreement)) {
      frame = plain;
      d.pivot_count = 0;
      pivots = PivotReport{};
      pivots.note = "the shoulders from the swing disagree with the T-pose on the body scale (bent elbows or a shrug?)";
    }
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
  q.offset_cost = static_cast<float>(translation_sq * d.inv_sigma_t_sq + rotation_sq * d.inv_sigma_r_sq +
                                     pivot_cost(d, yaw(frame.psi), frame.translation, frame.scale));
  q.arm_pivots = d.pivot_count;
  q.arms_down_note = pivots.note;
  if (d.pivot_count > 0) {
    q.min_arm_swing_rad = pivots.min_swing_rad;
    q.pivot_axis_residual_m = pivots.max_axis_residual_m;
  }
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
