// sparsecap-tool synth-clip: a motion clip the project makes itself, for the live demo and the
// soak on machines without the shared motion capture. A 19-joint humanoid with the cmu-daz
// joint names (so the cmu-daz sensor preset and VMC map apply), 1.75 m, in centimetres, rest
// pose = T-pose = frame 0, then seeded smooth motion: stepping in place, arm swings and reaches,
// knee bends, torso turns and leans (sums of sinusoids with random frequencies and phases).
#include <cmath>
#include <cstdio>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "commands.h"
#include "sparsecap/sim/random.h"
#include "sparsecap/tools/bvh.h"
#include "sparsecap/tools/bvh_pose.h"

namespace sparsecap::cli {
namespace {

struct SynthClipArgs {
  std::string out;
  double seconds = 30.0, fps = 60.0;
  std::uint64_t seed = 1;
};

Skeleton synth_humanoid() {
  Skeleton s;
  const auto add = [&](const char* name, const char* parent, Vec3 offset) {
    if (s.add_joint(name, parent == nullptr ? kNoJoint : s.find(parent), offset) != Result::ok) {
      throw std::runtime_error(std::string("cannot add joint ") + name);
    }
  };
  add("hip", nullptr, {0.0f, 0.95f, 0.0f});
  add("abdomen", "hip", {0.0f, 0.10f, 0.0f});
  add("chest", "abdomen", {0.0f, 0.20f, 0.0f});
  add("neck", "chest", {0.0f, 0.22f, 0.0f});
  add("head", "neck", {0.0f, 0.10f, 0.0f});
  for (const float side : {1.0f, -1.0f}) {
    const std::string p = side > 0 ? "l" : "r";
    add((p + "Collar").c_str(), "chest", {side * 0.04f, 0.18f, 0.0f});
    add((p + "Shldr").c_str(), (p + "Collar").c_str(), {side * 0.14f, 0.0f, 0.0f});
    add((p + "ForeArm").c_str(), (p + "Shldr").c_str(), {side * 0.29f, 0.0f, 0.0f});
    add((p + "Hand").c_str(), (p + "ForeArm").c_str(), {side * 0.26f, 0.0f, 0.0f});
    (void)s.set_end_site(s.find(p + "Hand"), {side * 0.18f, 0.0f, 0.0f});
    add((p + "Thigh").c_str(), "hip", {side * 0.09f, -0.05f, 0.0f});
    add((p + "Shin").c_str(), (p + "Thigh").c_str(), {0.0f, -0.43f, 0.0f});
    add((p + "Foot").c_str(), (p + "Shin").c_str(), {0.0f, -0.42f, 0.0f});
    (void)s.set_end_site(s.find(p + "Foot"), {0.0f, -0.05f, 0.15f});
  }
  (void)s.set_end_site(s.find("head"), {0.0f, 0.18f, 0.0f});
  return s;
}

/// A smooth random signal: three sinusoids (0.1-1.2 Hz) of random phase, peak about amplitude.
struct Wave {
  double f[3], phase[3];
  double amplitude;
  Wave(sim::Random& rng, double a) : amplitude(a) {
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

int run_synth_clip(const SynthClipArgs& a) {
  const Skeleton skeleton = synth_humanoid();
  sim::Random rng(a.seed);
  const float deg = 3.14159265f / 180.0f;
  Wave step(rng, 35 * deg), swing(rng, 50 * deg), lift(rng, 40 * deg), elbow(rng, 40 * deg), turn(rng, 30 * deg),
      lean(rng, 15 * deg), bend(rng, 25 * deg), sway(rng, 0.15), bob(rng, 0.04);
  const auto frames = static_cast<int>(a.seconds * a.fps) + 1;
  std::vector<Pose> poses(static_cast<std::size_t>(frames), Pose::rest(skeleton));
  const auto rot = [](float angle, const Vec3& axis) { return Quat(Eigen::AngleAxisf(angle, axis)); };
  for (int k = 1; k < frames; ++k) {
    // Blend in from the T-pose over the first second.
    const double t = k / a.fps;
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
      p.local_rotations[static_cast<std::size_t>(skeleton.find(n + "Shldr"))] =
          rot(w * swing(ts), Vec3::UnitX()) * rot(-side * w * lift(ts), Vec3::UnitZ());
      p.local_rotations[static_cast<std::size_t>(skeleton.find(n + "ForeArm"))] = rot(side * w * std::fabs(elbow(ts)), Vec3::UnitY());
      p.local_rotations[static_cast<std::size_t>(skeleton.find(n + "Thigh"))] = rot(-w * (std::fabs(step(ts)) + knee), Vec3::UnitX());
      p.local_rotations[static_cast<std::size_t>(skeleton.find(n + "Shin"))] = rot(w * (std::fabs(step(ts)) + 2 * knee), Vec3::UnitX());
    }
  }
  tools::BvhClip clip;
  if (tools::bvh_from_poses(skeleton, tools::default_bvh_channel_layout(skeleton), 0.01f, 1.0 / a.fps, poses, clip) != Result::ok) {
    throw std::runtime_error("the poses cannot be written as BVH");
  }
  if (const auto e = tools::write_bvh_file(a.out, clip)) throw std::runtime_error(e->format(a.out));
  std::printf("synth-clip: %s: %d frames at %.0f fps (frame 0: the T-pose), seed %llu\n", a.out.c_str(), frames, a.fps,
              static_cast<unsigned long long>(a.seed));
  return 0;
}

}  // namespace

void add_synth_clip_command(CLI::App& app, int& exit_status) {
  auto a = std::make_shared<SynthClipArgs>();
  CLI::App* cmd = app.add_subcommand("synth-clip", "Write a synthetic cmu-daz-like motion clip (T-pose at frame 0)");
  cmd->add_option("-o,--out", a->out, "BVH file to write")->required();
  cmd->add_option("--seconds", a->seconds, "Length")->check(CLI::Range(1.0, 3600.0));
  cmd->add_option("--fps", a->fps, "Frame rate")->check(CLI::Range(10.0, 240.0));
  cmd->add_option("--seed", a->seed, "Seed of the motion");
  cmd->callback([a, &exit_status] { exit_status = run_reporting_errors("synth-clip", [&] { return run_synth_clip(*a); }); });
}

}  // namespace sparsecap::cli
