#include "sparsecap/sim/humanoid.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "sparsecap/sim/random.h"
#include "sparsecap/tools/bvh.h"
#include "sparsecap/tools/bvh_pose.h"

namespace sparsecap::sim {
namespace {

/// A smooth random signal: three sinusoids (0.1-1.2 Hz) of random phase, peak about amplitude.
struct Wave {
  double f[3], phase[3];
  double amplitude;
  Wave(Random& rng, double a) : amplitude(a) {
    for (int i = 0; i < 3; ++i) {
      f[i] = 0.1 + 1.1 * rng.uniform();
      phase[i] = 6.2831853 * rng.uniform();
    }
  }
  float operator()(double t) const {
    double v = 0;
    for (int i = 0; i < 3; ++i) v += std::sin(6.2831853 * f[i] * t + phase[i]) / 3.0;
    return static_cast<float>(amplitude * v);
  }
};

JointIndex joint(const Skeleton& s, const std::string& name) {
  const JointIndex j = s.find(name);
  if (j == kNoJoint) throw std::runtime_error("the humanoid has no joint " + name);
  return j;
}

}  // namespace

Skeleton synth_humanoid(const HumanoidOptions& options) {
  Skeleton s;
  const auto add = [&](const std::string& name, const char* parent, Vec3 offset) {
    if (s.add_joint(name, parent == nullptr ? kNoJoint : s.find(parent), offset) != Result::ok) {
      throw std::runtime_error("cannot add joint " + name);
    }
  };
  add("hip", nullptr, {0.0f, 0.95f, 0.0f});
  add("abdomen", "hip", {0.0f, 0.10f, 0.0f});
  add("chest", "abdomen", {0.0f, 0.20f, 0.0f});
  add("neck", "chest", {0.0f, 0.22f, 0.0f});
  add("head", "neck", {0.0f, 0.10f, 0.0f});
  for (const float side : {1.0f, -1.0f}) {
    const std::string p = side > 0 ? "l" : "r";
    add(p + "Collar", "chest", {side * 0.04f, 0.18f, 0.0f});
    add(p + "Shldr", (p + "Collar").c_str(), {side * 0.14f, 0.0f, 0.0f});
    add(p + "ForeArm", (p + "Shldr").c_str(), {side * 0.29f, 0.0f, 0.0f});
    add(p + "Hand", (p + "ForeArm").c_str(), {side * 0.26f, 0.0f, 0.0f});
    if (options.fingers_and_toes) {
      for (int f = 0; f < 4; ++f) {
        std::string parent = p + "Hand";
        for (int seg = 0; seg < (f == 0 ? 2 : 3); ++seg) {  // a two-segment thumb
          const std::string name = p + "Finger" + std::to_string(f) + std::to_string(seg);
          const Vec3 offset =
              seg == 0 ? Vec3(0.08f * side, 0, 0.03f * (static_cast<float>(f) - 1.5f)) : Vec3(0.03f * side, 0, 0);
          add(name, parent.c_str(), offset);
          parent = name;
        }
      }
    } else {
      (void)s.set_end_site(s.find(p + "Hand"), {side * 0.18f, 0.0f, 0.0f});
    }
    add(p + "Thigh", "hip", {side * 0.09f, -0.05f, 0.0f});
    add(p + "Shin", (p + "Thigh").c_str(), {0.0f, -0.43f, 0.0f});
    add(p + "Foot", (p + "Shin").c_str(), {0.0f, -0.42f, 0.0f});
    if (options.fingers_and_toes) {
      add(p + "Toe", (p + "Foot").c_str(), {0.0f, -0.05f, 0.15f});
    } else {
      (void)s.set_end_site(s.find(p + "Foot"), {0.0f, -0.05f, 0.15f});
    }
  }
  (void)s.set_end_site(s.find("head"), {0.0f, 0.18f, 0.0f});
  return s;
}

SensorSet humanoid_sensor_set(const Skeleton& skeleton) {
  SensorSet set;
  for (const auto& [sensor, joint_name] :
       {std::pair{"pelvis", "hip"}, {"lhand", "lHand"}, {"rhand", "rHand"}, {"lankle", "lFoot"}, {"rankle", "rFoot"}}) {
    if (set.add(sensor, joint(skeleton, joint_name)) != Result::ok)
      throw std::runtime_error(std::string("cannot add sensor ") + sensor);
  }
  set.pelvis_forward_local = Vec3::UnitZ();
  return set;
}

std::vector<Pose> humanoid_motion(const Skeleton& skeleton, const HumanoidMotionOptions& options) {
  Random rng(options.seed);
  const float deg = 3.14159265f / 180.0f;
  Wave step(rng, 35 * deg), swing(rng, 50 * deg), lift(rng, 40 * deg), elbow(rng, 40 * deg), turn(rng, 30 * deg),
      lean(rng, 15 * deg), bend(rng, 25 * deg), sway(rng, 0.15), bob(rng, 0.04);
  const auto frames = static_cast<int>(options.seconds * options.fps) + 1;
  std::vector<Pose> poses(static_cast<std::size_t>(frames), Pose::rest(skeleton));
  const auto rot = [](float angle, const Vec3& axis) { return Quat(Eigen::AngleAxisf(angle, axis)); };
  const auto at = [&](const std::string& name) { return static_cast<std::size_t>(joint(skeleton, name)); };
  for (int k = 1; k < frames; ++k) {
    // Blend in from the T-pose over the first second.
    const double t = k / options.fps;
    const float w = static_cast<float>(std::min(1.0, t));
    Pose& p = poses[static_cast<std::size_t>(k)];
    const float knee = w * std::fabs(bend(t));
    p.local_translations[0] += w * Vec3(sway(t), bob(t) - 0.1f * knee, 0.0f);
    p.local_rotations[0] = rot(w * turn(t), Vec3::UnitY());
    p.local_rotations[1] = rot(w * lean(t), Vec3::UnitX());
    p.local_rotations[2] = rot(0.5f * w * turn(t + 1.3), Vec3::UnitY());
    for (const float side : {1.0f, -1.0f}) {
      const std::string n = side > 0 ? "l" : "r";
      const double ts = side > 0 ? t : t + 0.5;
      p.local_rotations[at(n + "Shldr")] = rot(w * swing(ts), Vec3::UnitX()) * rot(-side * w * lift(ts), Vec3::UnitZ());
      p.local_rotations[at(n + "ForeArm")] = rot(side * w * std::fabs(elbow(ts)), Vec3::UnitY());
      p.local_rotations[at(n + "Thigh")] = rot(-w * (std::fabs(step(ts)) + knee), Vec3::UnitX());
      p.local_rotations[at(n + "Shin")] = rot(w * (std::fabs(step(ts)) + 2 * knee), Vec3::UnitX());
    }
  }
  return poses;
}

int write_humanoid_clip(const std::filesystem::path& path, const HumanoidMotionOptions& options) {
  const Skeleton skeleton = synth_humanoid();
  const std::vector<Pose> poses = humanoid_motion(skeleton, options);
  tools::BvhClip clip;
  if (tools::bvh_from_poses(skeleton, tools::default_bvh_channel_layout(skeleton), 0.01f, 1.0 / options.fps, poses,
                            clip) != Result::ok) {
    throw std::runtime_error("the poses cannot be written as BVH");
  }
  if (const auto e = tools::write_bvh_file(path, clip)) throw std::runtime_error(e->format(path.string()));
  return static_cast<int>(poses.size());
}

}  // namespace sparsecap::sim
