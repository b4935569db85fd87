// sparsecap-tool take-accuracy: how close a recorded live take is to the clip the trackers
// played (tools/take_check).
#include <cstdio>
#include <memory>
#include <string>

#include "commands.h"
#include "sparsecap/take_check/take_accuracy.h"

namespace sparsecap::cli {

void add_take_accuracy_command(CLI::App& app, int& exit_status) {
  struct Args {
    std::string clip, take;
  };
  auto a = std::make_shared<Args>();
  CLI::App* cmd =
      app.add_subcommand("take-accuracy", "Joint error of a recorded take against the clip the trackers played");
  cmd->add_option("--clip", a->clip, "The BVH clip the emulator played")->required()->check(CLI::ExistingFile);
  cmd->add_option("--take", a->take, "The take `sparsecap run --record` wrote (a cut take reads too)")
      ->required()
      ->check(CLI::ExistingFile);
  cmd->callback([a, &exit_status] {
    exit_status = run_reporting_errors("take-accuracy", [&] {
      const auto clip = take_check::bvh_positions(a->clip, false);
      const auto take = take_check::bvh_positions(a->take, true);
      std::vector<int> matched;
      const std::vector<double> errors = take_check::track_clip_errors(clip, take, &matched);
      const take_check::TakeAccuracy s = take_check::summarize(errors, matched);
      std::printf(
          "take-accuracy: %d frames, pelvis-frame joint error against the clip: median %.1f cm, mean %.1f cm; "
          "in motion (%d frames past the T-pose): median %.1f cm, mean %.1f cm\n",
          s.frames, 100 * s.median_m, 100 * s.mean_m, s.motion_frames, 100 * s.motion_median_m, 100 * s.motion_mean_m);
      return s.frames > 0 ? 0 : 1;
    });
  });
}

}  // namespace sparsecap::cli
