#include "sparsecap/core/calibration.h"

#include "sparsecap/core/reconstructor.h"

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

// 1 / sigma^2 per axis of an isotropic 3-D error whose vector RMS is rms: sigma = rms / sqrt(3),
// so that |e|^2 / sigma^2 is -2 log of its density (up to a constant). The options give the
// vector RMS (a 3-6 cm offset in a random direction is 4.5 cm RMS, 2.6 cm per axis).
double per_axis_inverse_variance(float rms) { return 3.0 / (double{rms} * rms); }

// Angle between two unit quaternions in [0, pi], independent of their signs.
double angle_between(const Quatd& a, const Quatd& b) {
  const double d = std::min(1.0, std::abs(a.dot(b)));
  return 2.0 * std::acos(d);
}

// The database T-pose joints of the sensors, and the readings turned into model axes.
struct FitData {
  int n = 0;
  std::array<Vec3d, kMaxSensors> joint_position{};   // P_i, database size
  std::array<Quatd, kMaxSensors> joint_rotation{};   // Q_i
  std::array<Vec3d, kMaxSensors> sensor_position{};  // A^T p_i, performer size
  std::array<Quatd, kMaxSensors> sensor_rotation{};  // A^T q_i
  Vec3d joint_centroid = Vec3d::Zero();
  double joint_spread_sq = 0.0;  // sum |P_i - P_mean|^2
  double inv_sigma_t_sq = 1.0;
  double inv_sigma_r_sq = 1.0;
  double known_scale = 0.0;  // > 0: fixed
  double fallback_scale = 1.0;
  // Shoulder pivots from the arms-down hold (measure_pivots); none without one.
  int pivot_count = 0;
  std::array<Vec3d, 2> pivot_position{};  // A^T c_k, performer size
  std::array<Vec3d, 2> pivot_axis{};      // A^T a_k, unit
  std::array<Vec3d, 2> pivot_joint{};     // S_k, database size
  double inv_sigma_p_sq = 0.0;
  // The swing's expected axis in the database T-pose (the arm lowered about the body's forward
  // axis): up x (the arm's outward direction), horizontal, unit; its weight on the yaw.
  std::array<Vec3d, 2> pivot_expected_axis{};
  double inv_sigma_axis_sq = 0.0;
};

// The weight of pivot k at yaw r: (I - a a^T) / sigma_p^2, blind along the swing axis.
Eigen::Matrix3d pivot_weight(const FitData& d, const Quatd& r, int k) {
  const Vec3d a = r * d.pivot_axis[static_cast<std::size_t>(k)];
  return (Eigen::Matrix3d::Identity() - a * a.transpose()) * d.inv_sigma_p_sq;
}

// sum_k (horizontal angle between R a_k and the expected swing axis)^2 / sigma_axis^2: the
// facing the arms' swing shows.
double swing_axis_cost(const FitData& d, const Quatd& r) {
  double cost = 0.0;
  for (int k = 0; k < d.pivot_count; ++k) {
    const auto i = static_cast<std::size_t>(k);
    const Vec3d a = r * d.pivot_axis[i];
    const Vec3d& e = d.pivot_expected_axis[i];
    const double h = std::hypot(a.x(), a.z());
    if (!(h > 0.2)) continue;  // a swing about a near-vertical axis tells nothing about the yaw
    const double angle = std::atan2(a.z() * e.x() - a.x() * e.z(), a.x() * e.x() + a.z() * e.z());
    cost += angle * angle * d.inv_sigma_axis_sq;
  }
  return cost;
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
      num += (y[static_cast<std::size_t>(i)] - y_mean)
                 .dot(d.joint_position[static_cast<std::size_t>(i)] - d.joint_centroid);
    }
    f.scale = num / d.joint_spread_sq;
    if (!(f.scale > 0.0)) return f;  // a mirrored body: never the answer
  }
  if (d.pivot_count == 0) f.translation = f.scale * d.joint_centroid - y_mean;
  double cost = pivot_cost(d, r, f.translation, f.scale) + swing_axis_cost(d, r);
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
PivotReport measure_pivots(const CalibrationJob& job, const std::array<Transform, kMaxJoints>& world,
                           const Vec3d& placement, const Quatd& model_axes_from_is900, FitData* d) {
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
    if (!(a.position_spread_m[k] <= position_spread_limit(th.stillness, a, i, is_hand(i))) ||
        !(a.rotation_spread_rad[k] <= rotation_spread_limit(th.stillness, a, i))) {
      return fail("the sensors moved during the arms-down hold");
    }
    if (is_hand(i)) continue;
    if (!((m.position - t.mean[k].position).norm() <= th.max_torso_motion_m) ||
        !(rotation_angle_between(normalised(m.orientation), normalised(t.mean[k].orientation)) <=
          th.max_torso_turn_rad)) {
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
    Quatd turn =
        normalised(a.mean[k].orientation).cast<double>() * normalised(t.mean[k].orientation).cast<double>().conjugate();
    if (turn.w() < 0.0) turn.coeffs() *= -1.0;
    const double swing = 2.0 * std::acos(std::min(1.0, turn.w()));
    if (!(swing >= th.min_arm_swing_rad))
      return fail("an arm swung too little between the arms-down hold and the T-pose");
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
    Vec3d outward = (world[static_cast<std::size_t>(set.sensors[k].joint)].translation -
                     world[static_cast<std::size_t>(shoulder)].translation)
                        .cast<double>();
    outward.y() = 0.0;
    d->pivot_expected_axis[slot] = outward.norm() > 1e-6 ? Vec3d::UnitY().cross(outward).normalized() : Vec3d::Zero();
    report.min_swing_rad = std::min(report.min_swing_rad, static_cast<float>(swing));
    report.max_axis_residual_m = std::max(report.max_axis_residual_m, static_cast<float>(along));
  }
  d->inv_sigma_p_sq = per_axis_inverse_variance(job.options.pivot_rms_m);
  d->inv_sigma_axis_sq = job.options.swing_axis_rms_rad > 0.0f
                             ? 1.0 / (double{job.options.swing_axis_rms_rad} * job.options.swing_axis_rms_rad)
                             : 0.0;
  return report;
}

// One arm of the performer's own T-pose (CalibrationOptions::own_tpose_rms_rad): the database
// T-pose's shoulder, elbow and hand (database size, placed), and the estimate.
struct ArmModel {
  int sensor = -1;    // set index of the hand sensor
  int side = 0;       // 0 left, 1 right
  double sign = 1.0;  // +1 left, -1 right
  Vec3d shoulder = Vec3d::Zero(), elbow = Vec3d::Zero(), hand = Vec3d::Zero();
  Quatd hand_rotation = Quatd::Identity();
  Vec3d forward = Vec3d::UnitZ();  // the body's forward axis, horizontal
  Vec3d params = Vec3d::Zero();    // radians: upper arm lowered, elbow bent forward, hand turned
};

// The hand joint of the held pose: the upper arm turned down about the forward axis at the
// shoulder, then the forearm turned forward about the vertical at the elbow, then the hand
// turned about the forearm.
void held_hand(const ArmModel& arm, const Vec3d& params, Vec3d* position, Quatd* rotation) {
  const Quatd lower(Eigen::AngleAxisd(-arm.sign * params[0], arm.forward));
  const Quatd bend(Eigen::AngleAxisd(-arm.sign * params[1], Vec3d::UnitY()));
  const Vec3d elbow = arm.shoulder + lower * (arm.elbow - arm.shoulder);
  const Quatd forearm = bend * lower;
  *position = elbow + forearm * (arm.hand - arm.elbow);
  const Vec3d along = (*position - elbow).normalized();
  *rotation = (Quatd(Eigen::AngleAxisd(params[2], along)) * forearm * arm.hand_rotation).normalized();
}

// The arm's terms of J at a fixed frame, as a residual vector: the hand sensor's position and
// orientation against the held hand joint, and the pose prior.
Eigen::Matrix<double, 9, 1> arm_residual(const FitData& d, const ArmModel& arm, const FrameFit& frame,
                                         const Vec3d& params, double inv_sigma_pose) {
  Vec3d position;
  Quatd rotation;
  held_hand(arm, params, &position, &rotation);
  const auto k = static_cast<std::size_t>(arm.sensor);
  const Quatd r = yaw(frame.psi);
  Eigen::Matrix<double, 9, 1> residual;
  residual.head<3>() =
      (r * d.sensor_position[k] + frame.translation - frame.scale * position) * std::sqrt(d.inv_sigma_t_sq);
  Quatd error = rotation.conjugate() * (r * d.sensor_rotation[k]);
  if (error.w() < 0.0) error.coeffs() *= -1.0;
  const Eigen::AngleAxisd turn(error);
  residual.segment<3>(3) = turn.axis() * turn.angle() * std::sqrt(d.inv_sigma_r_sq);
  residual.tail<3>() = params * inv_sigma_pose;
  return residual;
}

// Gauss-Newton steps on one arm's pose at a fixed frame (numeric Jacobian), within +-40 degrees.
void refine_arm(const FitData& d, const FrameFit& frame, double inv_sigma_pose, ArmModel* arm) {
  constexpr double kStep = 1e-4;
  constexpr double kLimit = 0.7;
  for (int it = 0; it < 4; ++it) {
    const Eigen::Matrix<double, 9, 1> r0 = arm_residual(d, *arm, frame, arm->params, inv_sigma_pose);
    // The arm's lowering and elbow bend only: a hand turned about the forearm moves no sensor
    // position, so the hold cannot tell it from the mounting rotation (params[2] stays 0).
    Eigen::Matrix<double, 9, 2> jacobian;
    for (int c = 0; c < 2; ++c) {
      Vec3d plus = arm->params, minus = arm->params;
      plus[c] += kStep;
      minus[c] -= kStep;
      jacobian.col(c) =
          (arm_residual(d, *arm, frame, plus, inv_sigma_pose) - arm_residual(d, *arm, frame, minus, inv_sigma_pose)) /
          (2.0 * kStep);
    }
    const Eigen::Vector2d step = (jacobian.transpose() * jacobian).ldlt().solve(-jacobian.transpose() * r0);
    const Vec3d delta(step[0], step[1], 0.0);
    if (!std::isfinite(delta.norm())) return;
    arm->params = (arm->params + delta).cwiseMax(-kLimit).cwiseMin(kLimit);
    if (delta.norm() < 1e-6) return;
  }
}

}  // namespace

float position_spread_limit(const StillnessLimits& limits, const TPoseSamples& w, int sensor, bool is_hand) {
  const auto k = static_cast<std::size_t>(sensor);
  const float sway = is_hand ? limits.hand_sway_m : limits.body_sway_m;
  return sway + limits.noise_factor * w.position_noise_m[k] / std::sqrt(std::max(1.0f, w.smoothing_samples));
}

float rotation_spread_limit(const StillnessLimits& limits, const TPoseSamples& w, int sensor) {
  const auto k = static_cast<std::size_t>(sensor);
  return limits.sway_rad +
         limits.noise_factor * w.rotation_noise_rad[k] / std::sqrt(std::max(1.0f, w.smoothing_samples));
}

Result average_tpose_frames(std::span<const TrackerFrame> first, std::span<const TrackerFrame> second, int sensor_count,
                            TPoseSamples* out, double smoothing_s) {
  if (out == nullptr || sensor_count < 1 || sensor_count > kMaxSensors || first.size() + second.size() == 0 ||
      !std::isfinite(smoothing_s) || smoothing_s < 0.0) {
    return Result::invalid_argument;
  }
  for (const auto* part : {&first, &second}) {
    for (const TrackerFrame& f : *part) {
      if (f.sensor_count != sensor_count) return Result::invalid_argument;
    }
  }
  const std::size_t total = first.size() + second.size();
  const auto frame = [&](std::size_t j) -> const TrackerFrame& {
    return j < first.size() ? first[j] : second[j - first.size()];
  };
  TPoseSamples s;
  s.sensor_count = sensor_count;
  s.step_count = static_cast<int>(total);
  s.start_time_s = frame(0).time_s;
  s.end_time_s = frame(total - 1).time_s;
  const double half = 0.5 * smoothing_s;
  double window_samples = 0.0;
  int windows = 0;
  for (int i = 0; i < sensor_count; ++i) {
    const auto k = static_cast<std::size_t>(i);
    // Pass 1: the mean, with every orientation flipped into the first sample's hemisphere.
    int count = 0;
    Vec3d position_sum = Vec3d::Zero();
    Quatd reference = Quatd::Identity();
    Eigen::Vector4d rotation_sum = Eigen::Vector4d::Zero();
    const auto aligned = [&](const TrackerSample& t) {
      const Quatd q = normalised(t.orientation).cast<double>();
      return q.dot(reference) < 0.0 ? Eigen::Vector4d(-q.w(), -q.x(), -q.y(), -q.z())
                                    : Eigen::Vector4d(q.w(), q.x(), q.y(), q.z());
    };
    for (std::size_t j = 0; j < total; ++j) {
      const TrackerSample& t = frame(j).samples[k];
      if (!t.tracked) continue;
      if (count == 0) reference = normalised(t.orientation).cast<double>();
      rotation_sum += aligned(t);
      position_sum += t.position.cast<double>();
      ++count;
    }
    TrackerSample& mean = s.mean[k];
    if (count == 0) {
      mean = TrackerSample{};
      continue;
    }
    mean.tracked = count == s.step_count;
    mean.position = (position_sum / count).cast<float>();
    const auto to_quat = [](const Eigen::Vector4d& v) {
      const double n = v.norm();
      return n > 0.0 ? Quat(static_cast<float>(v[0] / n), static_cast<float>(v[1] / n), static_cast<float>(v[2] / n),
                            static_cast<float>(v[3] / n))
                     : Quat::Identity();
    };
    mean.orientation = to_quat(rotation_sum);
    // Pass 2: the centred moving average at every tracked sample (running sums over the samples
    // within half the smoothing time on either side), its spread about the mean, and the noise
    // the average removed.
    std::size_t lo = 0, hi = 0;  // window [lo, hi)
    Vec3d window_position = Vec3d::Zero();
    Eigen::Vector4d window_rotation = Eigen::Vector4d::Zero();
    int window_count = 0;
    float position_spread = 0.0f, rotation_spread = 0.0f;
    double noise_sq = 0.0, angle_sq = 0.0;
    for (std::size_t j = 0; j < total; ++j) {
      const TrackerSample& t = frame(j).samples[k];
      if (!t.tracked) continue;
      const double centre = frame(j).time_s;
      while (hi < total && frame(hi).time_s <= centre + half) {
        const TrackerSample& a = frame(hi).samples[k];
        if (a.tracked) {
          window_position += a.position.cast<double>();
          window_rotation += aligned(a);
          ++window_count;
        }
        ++hi;
      }
      while (lo < hi && frame(lo).time_s < centre - half) {
        const TrackerSample& a = frame(lo).samples[k];
        if (a.tracked) {
          window_position -= a.position.cast<double>();
          window_rotation -= aligned(a);
          --window_count;
        }
        ++lo;
      }
      if (window_count < 1) continue;
      const Vec3 smoothed = (window_position / window_count).cast<float>();
      const Quat smoothed_rotation = to_quat(window_rotation);
      position_spread = std::max(position_spread, (smoothed - mean.position).norm());
      rotation_spread = std::max(rotation_spread, rotation_angle_between(smoothed_rotation, mean.orientation));
      noise_sq += (t.position - smoothed).squaredNorm();
      const float a = rotation_angle_between(normalised(t.orientation), smoothed_rotation);
      angle_sq += double{a} * a;
      window_samples += window_count;
      ++windows;
    }
    s.position_spread_m[k] = position_spread;
    s.rotation_spread_rad[k] = rotation_spread;
    // The average over M samples leaves (M - 1) / M of the noise variance in the residuals.
    const double m = windows > 0 ? window_samples / windows : 1.0;
    const double keep = m > 1.0 ? (m - 1.0) / m : 1.0;
    s.position_noise_m[k] = smoothing_s > 0.0 ? static_cast<float>(std::sqrt(noise_sq / (3.0 * count * keep))) : 0.0f;
    s.rotation_noise_rad[k] = smoothing_s > 0.0 ? static_cast<float>(std::sqrt(angle_sq / (count * keep))) : 0.0f;
  }
  s.smoothing_samples = windows > 0 ? static_cast<float>(window_samples / windows) : 1.0f;
  *out = s;
  return Result::ok;
}

SensorSample Calibration::apply(int sensor, const TrackerSample& sample) const {
  const Transform tracker_from_sensor{normalised(sample.orientation), sample.position};
  const Transform model_from_joint =
      model_from_tracker * tracker_from_sensor * sensor_from_joint[static_cast<std::size_t>(sensor)];
  return {model_from_joint.translation / scale, normalised(model_from_joint.rotation)};
}

Result Calibration::apply(const TrackerFrame& frame, SensorFrame* out) const {
  if (out == nullptr || frame.sensor_count < 0 || frame.sensor_count > kMaxSensors) return Result::invalid_argument;
  out->time_s = frame.time_s;
  out->tracked = 0;
  for (int i = 0; i < kMaxSensors; ++i) {
    const auto s = static_cast<std::size_t>(i);
    if (i >= frame.sensor_count) {
      out->samples[s] = SensorSample{};
      continue;
    }
    out->samples[s] = apply(i, frame.samples[s]);
    if (frame.samples[s].tracked) out->tracked |= 1u << i;
  }
  return Result::ok;
}

TrackerSample Calibration::tracker_sample_from_joint(int sensor, const SensorSample& joint) const {
  const Transform model_from_joint{normalised(joint.orientation), joint.position * scale};
  const Transform tracker_from_sensor =
      model_from_tracker.inverse() * model_from_joint * sensor_from_joint[static_cast<std::size_t>(sensor)].inverse();
  return {tracker_from_sensor.translation, normalised(tracker_from_sensor.rotation), true};
}

Transform Calibration::performer_from_database(const Transform& database_pose) const {
  return {database_pose.rotation, database_pose.translation * scale};
}

void Calibration::to_performer_size(Pose* pose) const {
  for (int j = 0; j < pose->joint_count; ++j) pose->local_translations[static_cast<std::size_t>(j)] *= scale;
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
      !positive_finite(o.fallback_scale) || !positive_finite(o.pivot_rms_m) || !std::isfinite(o.known_scale) ||
      o.known_scale < 0.0f || !std::isfinite(o.floor_height_m) || !std::isfinite(o.own_tpose_rms_rad) ||
      o.own_tpose_rms_rad < 0.0f || !std::isfinite(o.own_tpose_wide_rms_rad) || o.own_tpose_wide_rms_rad < 0.0f) {
    return false;
  }
  if (fixed_frame != nullptr && (!std::isfinite(fixed_frame->facing_yaw_rad) || !finite(fixed_frame->translation) ||
                                 !std::isfinite(fixed_frame->scale) || fixed_frame->scale < 0.0f)) {
    return false;
  }
  return true;
}

namespace {

// Where the database T-pose is placed for the fit: on the floor (place_tpose_on_floor) and
// centred over the origin (center_tpose_horizontally), as a translation.
Vec3d tpose_placement(const CalibrationJob& job, const std::array<Transform, kMaxJoints>& world) {
  const Skeleton& skeleton = *job.skeleton;
  float shift = 0.0f;
  if (job.options.place_tpose_on_floor) {
    float lowest = std::numeric_limits<float>::infinity();
    for (JointIndex j = 0; j < skeleton.joint_count(); ++j) {
      const Transform& t = world[static_cast<std::size_t>(j)];
      lowest = std::min(lowest, t.translation.y());
      if (skeleton.has_end_site(j)) lowest = std::min(lowest, end_site_position(skeleton, j, t).y());
    }
    shift = job.options.floor_height_m - lowest;
  }
  const JointIndex root = 0;
  const Vec3 root_position = world[static_cast<std::size_t>(root)].translation;
  const bool centre = job.options.center_tpose_horizontally;
  return Vec3d(centre ? -root_position.x() : 0.0f, shift, centre ? -root_position.z() : 0.0f);
}

// The fit's data from the placed database T-pose and the T-pose readings (no pivots yet).
FitData fit_data(const CalibrationJob& job, const std::array<Transform, kMaxJoints>& world, const Vec3d& placement,
                 const Quatd& model_axes_from_is900) {
  FitData d;
  const int n = job.sensor_set->count;
  d.n = n;
  for (int i = 0; i < n; ++i) {
    const auto k = static_cast<std::size_t>(i);
    const Transform& joint = world[static_cast<std::size_t>(job.sensor_set->sensors[k].joint)];
    d.joint_position[k] = joint.translation.cast<double>() + placement;
    d.joint_rotation[k] = normalised(joint.rotation).cast<double>();
    d.sensor_position[k] = model_axes_from_is900 * job.tpose->mean[k].position.cast<double>();
    d.sensor_rotation[k] = model_axes_from_is900 * normalised(job.tpose->mean[k].orientation).cast<double>();
    d.joint_centroid += d.joint_position[k];
  }
  d.joint_centroid /= n;
  for (int i = 0; i < n; ++i)
    d.joint_spread_sq += (d.joint_position[static_cast<std::size_t>(i)] - d.joint_centroid).squaredNorm();
  d.inv_sigma_t_sq = per_axis_inverse_variance(job.options.offset_translation_rms_m);
  d.inv_sigma_r_sq = per_axis_inverse_variance(job.options.offset_rotation_rms_rad);
  d.known_scale = job.options.known_scale;
  d.fallback_scale = job.options.fallback_scale;
  return d;
}

// The shared frame, fitted alone or together with the performer's own arms (the T-pose's arm
// lowering and elbow bend, CalibrationOptions::own_tpose_rms_rad).
class FrameSolver {
 public:
  // sigma_pose: the arms' prior RMS (radians); 0 holds the database T-pose exactly.
  FrameSolver(const CalibrationJob& job, double sigma_pose)
      : job_(job), inv_sigma_pose_(sigma_pose > 0.0 ? 1.0 / sigma_pose : 0.0) {}

  // The arms whose pose is estimated: each hand sensor with a shoulder whose database arm is out.
  void add_arms(const std::array<Transform, kMaxJoints>& world, const Vec3d& placement, const FitData& d) {
    if (!(inv_sigma_pose_ > 0.0)) return;
    const SensorSet& set = *job_.sensor_set;
    const int hands[2] = {set.find("lhand"), set.find("rhand")};
    for (int side = 0; side < 2; ++side) {
      if (hands[side] < 0) continue;
      const JointIndex hand = set.sensors[static_cast<std::size_t>(hands[side])].joint;
      const JointIndex elbow = job_.skeleton->parent(hand);
      const JointIndex shoulder = elbow == kNoJoint ? kNoJoint : job_.skeleton->parent(elbow);
      if (shoulder == kNoJoint) continue;
      ArmModel& arm = arms_[static_cast<std::size_t>(arm_count_)];
      arm.sensor = hands[side];
      arm.side = side;
      arm.sign = side == 0 ? 1.0 : -1.0;
      arm.shoulder = world[static_cast<std::size_t>(shoulder)].translation.cast<double>() + placement;
      arm.elbow = world[static_cast<std::size_t>(elbow)].translation.cast<double>() + placement;
      arm.hand = d.joint_position[static_cast<std::size_t>(arm.sensor)];
      arm.hand_rotation = d.joint_rotation[static_cast<std::size_t>(arm.sensor)];
      Vec3d lateral = arm.hand - arm.shoulder;
      lateral.y() = 0.0;
      if (!(lateral.norm() > 0.05)) continue;  // the database pose's arm is not out: nothing to estimate
      arm.forward = arm.sign * lateral.normalized().cross(Vec3d::UnitY());
      ++arm_count_;
    }
  }

  // The shared frame from data: given by the mark (s fitted unless known) or fitted; false when
  // the fit gives no finite, positive scale.
  bool fit(const FitData& data, FrameFit* out) const {
    FrameFit f;
    const CalibrationFrame* fixed = job_.fixed_frame;
    if (fixed != nullptr) {
      f.psi = fixed->facing_yaw_rad;
      f.scale = fixed->scale;
      f.translation = fixed->translation.cast<double>();
      if (!(f.scale > 0.0)) f.scale = fit_scale_at_mark(data, f.psi, f.translation);
    } else {
      f = fit_frame(data);
      if (!std::isfinite(f.cost)) return false;
    }
    *out = f;
    return f.scale > 0.0 && std::isfinite(f.scale);
  }

  // The frame and the arms' pose together: from the database T-pose, alternating.
  bool fit_with_arms(FitData* data, FrameFit* out) {
    for (int a = 0; a < arm_count_; ++a) arms_[static_cast<std::size_t>(a)].params = Vec3d::Zero();
    place_arms(data);
    if (!fit(*data, out)) return false;
    for (int round = 0; round < 4 && arm_count_ > 0; ++round) {
      for (int a = 0; a < arm_count_; ++a)
        refine_arm(*data, *out, inv_sigma_pose_, &arms_[static_cast<std::size_t>(a)]);
      place_arms(data);
      if (!fit(*data, out)) return false;
    }
    return true;
  }

  int arm_count() const { return arm_count_; }

  // The arms' pose prior cost, and their estimates into q.
  double report_arms(CalibrationQuality* q) const {
    double pose_cost = 0.0;
    for (int a = 0; a < arm_count_; ++a) {
      const ArmModel& arm = arms_[static_cast<std::size_t>(a)];
      pose_cost += arm.params.squaredNorm() * inv_sigma_pose_ * inv_sigma_pose_;
      const auto side = static_cast<std::size_t>(arm.side);
      q->arm_lowered_rad[side] = static_cast<float>(arm.params[0]);
      q->elbow_bent_rad[side] = static_cast<float>(arm.params[1]);
    }
    return pose_cost;
  }

 private:
  // The held hands into data, and its centroid and spread again.
  void place_arms(FitData* data) const {
    const int n = data->n;
    for (int a = 0; a < arm_count_; ++a) {
      const ArmModel& arm = arms_[static_cast<std::size_t>(a)];
      const auto k = static_cast<std::size_t>(arm.sensor);
      held_hand(arm, arm.params, &data->joint_position[k], &data->joint_rotation[k]);
    }
    data->joint_centroid = Vec3d::Zero();
    for (int i = 0; i < n; ++i) data->joint_centroid += data->joint_position[static_cast<std::size_t>(i)];
    data->joint_centroid /= n;
    data->joint_spread_sq = 0.0;
    for (int i = 0; i < n; ++i) {
      data->joint_spread_sq += (data->joint_position[static_cast<std::size_t>(i)] - data->joint_centroid).squaredNorm();
    }
  }

  const CalibrationJob& job_;
  double inv_sigma_pose_;
  std::array<ArmModel, 2> arms_{};
  int arm_count_ = 0;
};

// The shoulders must tell the same size as the T-pose alone, within what its offsets allow: a
// swing with bent elbows or a shrug moves the pivots and says otherwise (compared with the arms'
// pose as the fit with the pivots found it). When they disagree, refits the T-pose alone, arms
// and all, as if no arms-down hold had been passed. false when a fit fails.
bool check_pivot_scale(const CalibrationJob& job, FrameSolver& solver, FitData* d, FrameFit* frame,
                       PivotReport* pivots) {
  if (d->pivot_count == 0 || d->known_scale > 0.0 || (job.fixed_frame != nullptr && job.fixed_frame->scale > 0.0)) {
    return true;
  }
  FitData alone = *d;
  alone.pivot_count = 0;
  FrameFit plain;
  if (!solver.fit(alone, &plain)) return false;
  if (std::abs(frame->scale / plain.scale - 1.0) <= job.thresholds.max_pivot_scale_disagreement) return true;
  d->pivot_count = 0;
  if (!solver.fit_with_arms(d, frame)) return false;
  *pivots = PivotReport{};
  pivots->note = "the shoulders from the swing disagree with the T-pose on the body scale (bent elbows or a shrug?)";
  return true;
}

// The mounting offsets of c (its frame set) from the fitted T-pose, and their figures in q;
// out_moved / out_turned when a sensor was not still during the T-pose window.
// A failed check of CalibrationQuality: on which sensor (-1: the whole body), the value and the
// limit it broke, in unit.
struct CheckFailure {
  int sensor = -1;
  float value = 0.0f;
  float limit = 0.0f;
  const char* unit = "";
  bool failed() const { return limit > 0.0f; }
};

void fit_offsets(const CalibrationJob& job, const FitData& d, const FrameFit& frame, Calibration* c,
                 CalibrationQuality* q, double* out_translation_sq, double* out_rotation_sq, CheckFailure* out_moved,
                 CheckFailure* out_turned) {
  const TPoseSamples& tpose = *job.tpose;
  const CalibrationThresholds& thresholds = job.thresholds;
  CheckFailure moved, turned;
  double translation_sq = 0.0, rotation_sq = 0.0;
  for (int i = 0; i < d.n; ++i) {
    const auto k = static_cast<std::size_t>(i);
    const Transform model_from_sensor =
        c->model_from_tracker * Transform{normalised(tpose.mean[k].orientation), tpose.mean[k].position};
    const Transform model_from_joint{d.joint_rotation[k].cast<float>(),
                                     (frame.scale * d.joint_position[k]).cast<float>()};
    Transform& offset = c->sensor_from_joint[k];
    offset = model_from_sensor.inverse() * model_from_joint;
    offset.rotation = normalised(offset.rotation);
    const float t = offset.translation.norm();
    const float a = rotation_angle_between(offset.rotation, Quat::Identity());
    translation_sq += double{t} * t;
    rotation_sq += double{a} * a;
    if (t > q->max_offset_translation_m || q->max_offset_translation_sensor < 0) {
      q->max_offset_translation_m = t;
      q->max_offset_translation_sensor = i;
    }
    if (a > q->max_offset_rotation_rad || q->max_offset_rotation_sensor < 0) {
      q->max_offset_rotation_rad = a;
      q->max_offset_rotation_sensor = i;
    }
    q->position_spread_m = std::max(q->position_spread_m, tpose.position_spread_m[k]);
    q->rotation_spread_rad = std::max(q->rotation_spread_rad, tpose.rotation_spread_rad[k]);
    const bool hand = i == job.sensor_set->find("lhand") || i == job.sensor_set->find("rhand");
    const float spread_limit = position_spread_limit(thresholds.stillness, tpose, i, hand);
    if (!moved.failed() && !(tpose.position_spread_m[k] <= spread_limit)) {
      moved = {i, 100.0f * tpose.position_spread_m[k], 100.0f * spread_limit, "cm"};
    } else if (!moved.failed() && !(tpose.position_noise_m[k] <= thresholds.stillness.max_position_noise_m)) {
      moved = {i, 100.0f * tpose.position_noise_m[k], 100.0f * thresholds.stillness.max_position_noise_m, "cm"};
    }
    const float turn_limit = rotation_spread_limit(thresholds.stillness, tpose, i);
    if (!turned.failed() && !(tpose.rotation_spread_rad[k] <= turn_limit)) {
      turned = {i, radians_to_degrees(tpose.rotation_spread_rad[k]), radians_to_degrees(turn_limit), "deg"};
    } else if (!turned.failed() && !(tpose.rotation_noise_rad[k] <= thresholds.stillness.max_rotation_noise_rad)) {
      turned = {i, radians_to_degrees(tpose.rotation_noise_rad[k]),
                radians_to_degrees(thresholds.stillness.max_rotation_noise_rad), "deg"};
    }
  }
  *out_translation_sq = translation_sq;
  *out_rotation_sq = rotation_sq;
  *out_moved = moved;
  *out_turned = turned;
}

// Scales implied by single pairs: their disagreement shows offsets, or a pose that is not the
// T-pose. Sets q->scale_pairs and q->scale_spread.
void pair_scale_spread(const FitData& d, const FrameFit& frame, CalibrationQuality* q) {
  double lowest_pair = std::numeric_limits<double>::infinity(), highest_pair = 0.0;
  for (int i = 0; i < d.n; ++i) {
    for (int j = i + 1; j < d.n; ++j) {
      const auto a = static_cast<std::size_t>(i), b = static_cast<std::size_t>(j);
      const double database = (d.joint_position[a] - d.joint_position[b]).norm();
      if (database < 0.3) continue;
      const double implied = (d.sensor_position[a] - d.sensor_position[b]).norm() / database;
      lowest_pair = std::min(lowest_pair, implied);
      highest_pair = std::max(highest_pair, implied);
      ++q->scale_pairs;
    }
  }
  q->scale_spread = q->scale_pairs >= 2 ? static_cast<float>((highest_pair - lowest_pair) / frame.scale) : 0.0f;
}

// The first check the calibration fails into q (CalibrationQuality::failure and its sensor,
// value and limit); "" when every check passes.
void first_failure(const CalibrationThresholds& th, const Calibration& c, const CheckFailure& moved,
                   const CheckFailure& turned, CalibrationQuality* q) {
  const auto fail = [q](const char* what, const CheckFailure& check) {
    q->failure = what;
    q->failure_sensor = check.sensor;
    q->failure_value = check.value;
    q->failure_limit = check.limit;
    q->failure_unit = check.unit;
  };
  if (moved.failed()) return fail("the sensors moved during the T-pose window (position spread)", moved);
  if (turned.failed()) return fail("the sensors turned during the T-pose window (rotation spread)", turned);
  if (!(c.scale >= th.min_scale))
    return fail("the body scale is implausible", {-1, 100.0f * c.scale, 100.0f * th.min_scale, "%"});
  if (!(c.scale <= th.max_scale))
    return fail("the body scale is implausible", {-1, 100.0f * c.scale, 100.0f * th.max_scale, "%"});
  if (!(q->scale_spread <= th.max_scale_spread)) {
    return fail("sensor pairs disagree on the body scale",
                {-1, 100.0f * q->scale_spread, 100.0f * th.max_scale_spread, "%"});
  }
  if (!(q->max_offset_translation_m <= th.max_offset_translation_m)) {
    return fail("a sensor lies too far from its joint in the T-pose (mounting offset too large)",
                {q->max_offset_translation_sensor, 100.0f * q->max_offset_translation_m,
                 100.0f * th.max_offset_translation_m, "cm"});
  }
  if (!(q->max_offset_rotation_rad <= th.max_offset_rotation_rad)) {
    return fail("a sensor is turned too far from its joint in the T-pose (mounting rotation too large)",
                {q->max_offset_rotation_sensor, radians_to_degrees(q->max_offset_rotation_rad),
                 radians_to_degrees(th.max_offset_rotation_rad), "deg"});
  }
  fail("", CheckFailure{});
}

}  // namespace

namespace {

// One hypothesis about the held arms, solved and judged: the calibration, its quality, and
// J + 2 k log(sigma_pose) (k the arms' estimated angles), the prior's normalisation included so
// that hypotheses with different priors compare as -2 log posterior.
struct Hypothesis {
  Calibration calibration{};
  CalibrationQuality quality{};
  double score = std::numeric_limits<double>::infinity();
};

// Solves the calibration with the arms' prior RMS sigma_pose; false when a fit fails.
bool solve_hypothesis(const CalibrationJob& job, const std::array<Transform, kMaxJoints>& world, const Vec3d& placement,
                      const Quatd& model_axes_from_is900, const FitData& data, const PivotReport& measured_pivots,
                      double sigma_pose, Hypothesis* out) {
  const int n = job.sensor_set->count;
  FitData d = data;
  FrameSolver solver(job, sigma_pose);
  solver.add_arms(world, placement, d);
  FrameFit frame;
  if (!solver.fit_with_arms(&d, &frame)) return false;
  PivotReport pivots = measured_pivots;
  if (!check_pivot_scale(job, solver, &d, &frame, &pivots)) return false;

  Calibration& c = out->calibration;
  c = Calibration{};
  c.sensor_count = n;
  c.facing_yaw_rad = static_cast<float>(frame.psi);
  c.scale = static_cast<float>(frame.scale);
  c.model_from_tracker.rotation = normalised((yaw(frame.psi) * model_axes_from_is900).cast<float>());
  c.model_from_tracker.translation = frame.translation.cast<float>();
  CalibrationQuality& q = out->quality;
  q = CalibrationQuality{};
  CheckFailure moved, turned;
  double translation_sq = 0.0, rotation_sq = 0.0;
  fit_offsets(job, d, frame, &c, &q, &translation_sq, &rotation_sq, &moved, &turned);
  const double pose_cost = solver.report_arms(&q);
  q.offset_cost = static_cast<float>(translation_sq * d.inv_sigma_t_sq + rotation_sq * d.inv_sigma_r_sq +
                                     pivot_cost(d, yaw(frame.psi), frame.translation, frame.scale) +
                                     swing_axis_cost(d, yaw(frame.psi)) + pose_cost);
  q.arm_pivots = d.pivot_count;
  q.arms_down_note = pivots.note;
  if (d.pivot_count > 0) {
    q.min_arm_swing_rad = pivots.min_swing_rad;
    q.pivot_axis_residual_m = pivots.max_axis_residual_m;
  }
  q.rms_offset_translation_m = static_cast<float>(std::sqrt(translation_sq / n));
  q.rms_offset_rotation_rad = static_cast<float>(std::sqrt(rotation_sq / n));
  pair_scale_spread(d, frame, &q);
  first_failure(job.thresholds, c, moved, turned, &q);
  q.passed = q.failure[0] == '\0';
  const int estimated_angles = 2 * solver.arm_count();
  out->score = q.offset_cost + (sigma_pose > 0.0 ? 2.0 * estimated_angles * std::log(sigma_pose) : 0.0);
  return true;
}

}  // namespace

Result CalibrationJob::run() const {
  if (!validate()) return Result::invalid_argument;

  // The database T-pose, optionally standing on the floor, and the readings in model axes.
  std::array<Transform, kMaxJoints> world;
  const ForwardKinematicsJob fk{skeleton, calibration_pose, std::span<Transform>(world.data(), world.size())};
  if (fk.run() != Result::ok) return Result::invalid_argument;
  const Vec3d placement = tpose_placement(*this, world);
  const Quatd model_axes_from_is900 = is900_from_model_axes().cast<double>().conjugate();
  FitData d = fit_data(*this, world, placement, model_axes_from_is900);
  const PivotReport measured_pivots =
      arms_down != nullptr ? measure_pivots(*this, world, placement, model_axes_from_is900, &d) : PivotReport{};

  // The frame, with the performer's own arms (the pivots kept only when they agree on the
  // scale), under each hypothesis of CalibrationOptions: a performer close to the database's
  // T-pose and, when set, one who holds their own, farther off. The more probable one is kept,
  // except that one passing its checks is preferred to one that does not.
  Hypothesis best;
  if (!solve_hypothesis(*this, world, placement, model_axes_from_is900, d, measured_pivots, options.own_tpose_rms_rad,
                        &best)) {
    return Result::invalid_argument;
  }
  if (options.own_tpose_rms_rad > 0.0f && options.own_tpose_wide_rms_rad > options.own_tpose_rms_rad) {
    Hypothesis wide;
    if (solve_hypothesis(*this, world, placement, model_axes_from_is900, d, measured_pivots,
                         options.own_tpose_wide_rms_rad, &wide)) {
      const bool better = wide.quality.passed == best.quality.passed ? wide.score < best.score : wide.quality.passed;
      if (better) best = wide;
    }
  }
  *out_calibration = best.calibration;
  if (out_quality != nullptr) *out_quality = best.quality;
  return Result::ok;
}

}  // namespace sparsecap
