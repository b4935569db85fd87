// sparsecap-tool synth-clip: a motion clip the project makes itself, for the live demo and the
// soak on machines without the shared motion capture: the humanoid of tools/sim (humanoid.h)
// playing its seeded motion, written in centimetres; frame 0 is the T-pose.
#include <cstdio>
#include <memory>
#include <string>

#include "commands.h"
#include "sparsecap/sim/humanoid.h"

namespace sparsecap::cli {
namespace {

struct SynthClipArgs {
  std::string out;
  double seconds = 30.0, fps = 60.0;
  std::uint64_t seed = 1;
};

int run_synth_clip(const SynthClipArgs& a) {
  const int frames = sim::write_humanoid_clip(a.out, {a.seconds, a.fps, a.seed});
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
  cmd->callback(
      [a, &exit_status] { exit_status = run_reporting_errors("synth-clip", [&] { return run_synth_clip(*a); }); });
}

}  // namespace sparsecap::cli
