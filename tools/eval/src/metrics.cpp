#include "sparsecap/eval/metrics.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string_view>

#include "sparsecap/core/sensor_features.h"
#include "sparsecap/platform/humanoid_bone_map.h"

namespace sparsecap::eval {
namespace {

bool contains_any(std::string_view name, std::initializer_list<std::string_view> parts) {
  return std::any_of(parts.begin(), parts.end(),
                     [&](std::string_view p) { return name.find(p) != std::string_view::npos; });
}

constexpr double kDegreesPerRadian = 57.29577951308232;

// The delay tau, frames, in [-2, 4] in steps of 0.02, that maximises score(whole, frac): the
// ground truth tau frames earlier than frame f is (1 - frac) truth[f - whole] + frac truth[f -
// whole - 1] (linear interpolation). Scores sum over frames [8, n - 8), which every shift keeps
// inside the take.
template <typename Score>
double best_delay(Score score) {
  double best_tau = 0.0, best_score = -std::numeric_limits<double>::infinity();
  for (int step = -100; step <= 200; ++step) {
    const double tau = 0.02 * step;
    const auto whole = static_cast<std::ptrdiff_t>(std::floor(tau));
    const double value = score(whole, static_cast<float>(tau - static_cast<double>(whole)));
    if (value > best_score) {
      best_score = value;
      best_tau = tau;
    }
  }
  return best_tau;
}

// The body joints' delay: least squares between the predicted positions and the shifted truth.
double body_lag(const std::vector<FrameJoints>& predicted, const std::vector<FrameJoints>& truth,
                const std::vector<JointIndex>& body) {
  const std::size_t n = predicted.size();
  return best_delay([&](std::ptrdiff_t whole, float frac) {
    double cost = 0.0;
    for (std::size_t f = 8; f + 8 < n; ++f) {
      const auto a = static_cast<std::size_t>(static_cast<std::ptrdiff_t>(f) - whole);  // truth at f - whole
      for (JointIndex j : body) {
        const auto k = static_cast<std::size_t>(j);
        const Vec3 shifted = (1.0f - frac) * truth[a].world_positions[k] + frac * truth[a - 1].world_positions[k];
        cost += (predicted[f].world_positions[k] - shifted).squaredNorm();
      }
    }
    return -cost;
  });
}

// The end effectors' delay: the normalised cross-correlation of the predicted velocity tracks
// (first differences of every end effector's x, y, z) with the shifted truth's. Velocities, not
// positions: a constant offset (a calibration residual) must not bias the peak.
double end_effector_lag(const std::vector<FrameJoints>& predicted, const std::vector<FrameJoints>& truth,
                        const std::vector<JointIndex>& end_effectors) {
  const std::size_t n = predicted.size();
  if (end_effectors.empty()) return 0.0;
  auto velocity = [](const std::vector<FrameJoints>& s, std::size_t f, std::size_t k) -> Vec3 {
    return s[f].world_positions[k] - s[f - 1].world_positions[k];
  };
  return best_delay([&](std::ptrdiff_t whole, float frac) {
    double cross = 0.0, predicted_energy = 0.0, truth_energy = 0.0;
    for (std::size_t f = 8; f + 8 < n; ++f) {
      const auto a = static_cast<std::size_t>(static_cast<std::ptrdiff_t>(f) - whole);
      for (JointIndex j : end_effectors) {
        const auto k = static_cast<std::size_t>(j);
        const Vec3 shifted = (1.0f - frac) * velocity(truth, a, k) + frac * velocity(truth, a - 1, k);
        const Vec3 v = velocity(predicted, f, k);
        cross += v.dot(shifted);
        predicted_energy += v.squaredNorm();
        truth_energy += shifted.squaredNorm();
      }
    }
    const double norm = std::sqrt(predicted_energy * truth_energy);
    return norm > 0.0 ? cross / norm : 0.0;
  });
}

}  // namespace

MetricJoints default_metric_joints(const Skeleton& skeleton, const std::vector<JointIndex>& sensor_joints) {
  MetricJoints out;
  static constexpr std::string_view kDazBody[] = {
      "hip",      "abdomen", "chest", "neck",   "head",   "lCollar", "rCollar", "lShldr", "rShldr", "lForeArm",
      "rForeArm", "lHand",   "rHand", "lThigh", "rThigh", "lShin",   "rShin",   "lFoot",  "rFoot"};
  bool daz = true;
  for (std::string_view name : kDazBody) daz = daz && skeleton.find(name) != kNoJoint;
  // Other shared families: the 19 joints their humanoid bone map names (the same bones).
  const platform::HumanoidBoneMap& family = platform::bone_map_for(skeleton);
  std::size_t named = 0;
  for (const auto& entry : family.bones) named += skeleton.find(entry.first) != kNoJoint ? 1 : 0;
  if (daz) {
    for (std::string_view name : kDazBody) out.body.push_back(skeleton.find(name));
  } else if (named == family.bones.size()) {
    for (JointIndex j = 0; j < skeleton.joint_count(); ++j) {
      for (const auto& entry : family.bones) {
        if (skeleton.name(j) == entry.first) out.body.push_back(j);
      }
    }
  } else {
    for (int j = 0; j < skeleton.joint_count(); ++j) {
      const std::string_view name = skeleton.name(static_cast<JointIndex>(j));
      if (!contains_any(name, {"Thumb", "Index", "Mid", "Ring", "Pinky", "Finger", "Toe", "Eye", "eye", "Jaw", "Tongue",
                               "Teeth", "Facial", "Breast", "thumb", "index", "finger"})) {
        out.body.push_back(static_cast<JointIndex>(j));
      }
    }
  }
  out.root = 0;
  for (int j = 0; j < skeleton.joint_count(); ++j) {
    const std::string_view name = skeleton.name(static_cast<JointIndex>(j));
    if (name == "head" || name == "Head" || name.ends_with("_Head") || name.ends_with(":Head")) {
      out.head = static_cast<JointIndex>(j);
      break;
    }
  }
  for (JointIndex j : sensor_joints) {
    if (j == 0) continue;
    out.end_effectors.push_back(j);
    if (contains_any(skeleton.name(j), {"Foot", "foot", "Ankle", "ankle"})) out.feet.push_back(j);
  }
  return out;
}

void MetricAccumulator::add_take(const std::vector<FrameJoints>& predicted, const std::vector<FrameJoints>& truth,
                                 const MetricJoints& joints, double fps, const SkateThresholds& thresholds) {
  const std::size_t n = std::min(predicted.size(), truth.size());
  frames += n;
  for (std::size_t f = 0; f < n; ++f) {
    const FrameJoints& p = predicted[f];
    const FrameJoints& t = truth[f];
    if (joints.head != kNoJoint && rotation_angle_between(t.local_rotations[static_cast<std::size_t>(joints.head)],
                                                          Quat::Identity()) > joints.max_truth_head_rotation_rad) {
      ++corrupt_frames;
      continue;
    }
    const auto r = static_cast<std::size_t>(joints.root);
    const Vec3 root_p = p.world_positions[r], root_t = t.world_positions[r];
    joint_rotation_error.resize(joints.body.size(), 0.0);
    joint_position_error.resize(joints.body.size(), 0.0);
    ++joint_frames;
    for (std::size_t b = 0; b < joints.body.size(); ++b) {
      const auto k = static_cast<std::size_t>(joints.body[b]);
      joint_rotation_error[b] += rotation_angle_between(p.local_rotations[k], t.local_rotations[k]);
      joint_position_error[b] += (p.world_positions[k] - t.world_positions[k]).norm();
    }
    for (JointIndex j : joints.body) {
      const auto k = static_cast<std::size_t>(j);
      position_error += (p.world_positions[k] - t.world_positions[k]).norm();
      position_error_rr += ((p.world_positions[k] - root_p) - (t.world_positions[k] - root_t)).norm();
      ++position_count;
      rotation_error += rotation_angle_between(p.local_rotations[k], t.local_rotations[k]);
      ++rotation_count;
      const Vec3 d = rotation_log(p.local_rotations[k]) - rotation_log(t.local_rotations[k]);
      mpjre += d.cwiseAbs().sum();
      mpjre_count += 3;
    }
    for (JointIndex j : joints.end_effectors) {
      const auto k = static_cast<std::size_t>(j);
      ee_error += (p.world_positions[k] - t.world_positions[k]).norm();
      ++ee_count;
    }
  }
  // Jitter: third finite difference of positions times fps^3.
  const double fps3 = fps * fps * fps;
  for (std::size_t f = 3; f < n; ++f) {
    for (JointIndex j : joints.body) {
      const auto k = static_cast<std::size_t>(j);
      auto third = [&](const std::vector<FrameJoints>& s) {
        return (s[f].world_positions[k] - 3.0f * s[f - 1].world_positions[k] + 3.0f * s[f - 2].world_positions[k] -
                s[f - 3].world_positions[k])
            .norm();
      };
      jitter += third(predicted) * fps3;
      jitter_gt += third(truth) * fps3;
      ++jitter_count;
    }
  }
  // Lag: the delays of the body joints and of the end effectors behind the ground truth (the
  // helpers above), weighted by the take's frames.
  if (n > 16) {
    lag_frames += body_lag(predicted, truth, joints.body) * static_cast<double>(n);
    ee_lag_frames += end_effector_lag(predicted, truth, joints.end_effectors) * static_cast<double>(n);
    lag_weight += n;
  }
  // Skate: predicted horizontal foot speed while the ground-truth foot is planted.
  for (JointIndex j : joints.feet) {
    const auto k = static_cast<std::size_t>(j);
    float lowest = std::numeric_limits<float>::infinity();
    for (std::size_t f = 0; f < n; ++f) lowest = std::min(lowest, truth[f].world_positions[k].y());
    for (std::size_t f = 1; f < n; ++f) {
      auto horizontal_speed = [&](const std::vector<FrameJoints>& s) {
        Vec3 d = s[f].world_positions[k] - s[f - 1].world_positions[k];
        d.y() = 0.0f;
        return static_cast<double>(d.norm()) * fps;
      };
      const bool planted = truth[f].world_positions[k].y() < lowest + thresholds.height_margin_m &&
                           horizontal_speed(truth) < thresholds.speed_mps;
      if (!planted) continue;
      skate += horizontal_speed(predicted);
      ++skate_count;
    }
  }
}

void MetricAccumulator::merge(const MetricAccumulator& o) {
  position_error += o.position_error;
  position_error_rr += o.position_error_rr;
  rotation_error += o.rotation_error;
  mpjre += o.mpjre;
  ee_error += o.ee_error;
  position_count += o.position_count;
  rotation_count += o.rotation_count;
  mpjre_count += o.mpjre_count;
  ee_count += o.ee_count;
  jitter += o.jitter;
  jitter_gt += o.jitter_gt;
  jitter_count += o.jitter_count;
  if (joint_rotation_error.size() < o.joint_rotation_error.size()) {
    joint_rotation_error.resize(o.joint_rotation_error.size(), 0.0);
    joint_position_error.resize(o.joint_position_error.size(), 0.0);
  }
  for (std::size_t b = 0; b < o.joint_rotation_error.size(); ++b) {
    joint_rotation_error[b] += o.joint_rotation_error[b];
    joint_position_error[b] += o.joint_position_error[b];
  }
  joint_frames += o.joint_frames;
  corrupt_frames += o.corrupt_frames;
  lag_frames += o.lag_frames;
  ee_lag_frames += o.ee_lag_frames;
  lag_weight += o.lag_weight;
  skate += o.skate;
  skate_count += o.skate_count;
  frames += o.frames;
}

Metrics MetricAccumulator::result() const {
  auto mean = [](double sum, std::size_t count) { return count > 0 ? sum / static_cast<double>(count) : 0.0; };
  Metrics m;
  m.mpjpe_cm = 100.0 * mean(position_error, position_count);
  m.mpjpe_rr_cm = 100.0 * mean(position_error_rr, position_count);
  m.rot_deg = kDegreesPerRadian * mean(rotation_error, rotation_count);
  m.mpjre_deg = kDegreesPerRadian * mean(mpjre, mpjre_count);
  m.ee_cm = 100.0 * mean(ee_error, ee_count);
  m.jitter = mean(jitter, jitter_count);
  m.jitter_gt = mean(jitter_gt, jitter_count);
  m.lag_frames = mean(lag_frames, lag_weight);
  m.ee_lag_frames = mean(ee_lag_frames, lag_weight);
  m.corrupt_frames = corrupt_frames;
  for (std::size_t b = 0; b < joint_rotation_error.size(); ++b) {
    m.joint_rot_deg.push_back(kDegreesPerRadian * mean(joint_rotation_error[b], joint_frames));
    m.joint_position_cm.push_back(100.0 * mean(joint_position_error[b], joint_frames));
  }
  m.skate_cms = 100.0 * mean(skate, skate_count);
  m.frames = frames;
  return m;
}

}  // namespace sparsecap::eval
