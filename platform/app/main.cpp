// sparsecap: the capture program of the board. Subcommands:
//   run     the live capture daemon (platform/live, docs/run.md)
//   replay  offline reconstruction of a tracker recording (CSV) into a BVH take
#include <CLI/CLI.hpp>

#include <cmath>
#include <cstdio>
#include <exception>
#include <limits>
#include <string>
#include <vector>

#include "cmd_run.h"
#include "sparsecap/core/reconstructor.h"
#include "sparsecap/live/run_config.h"
#include "sparsecap/platform/bvh_writer.h"
#include "sparsecap/platform/calibration_report.h"
#include "sparsecap/platform/database.h"
#include "sparsecap/platform/session_start.h"
#include "sparsecap/replay/recording.h"
#include "sparsecap/replay/session.h"

namespace {

struct ReplayArgs {
  std::string db, sensors, out, method = "auto";
  int k = 8;
  bool no_filter = false, no_ik = false, input_filter = false, no_input_filter = false;
  /// The calibration mark: facing yaw (degrees), b (x, y, z metres) and optionally the scale.
  std::vector<float> mark;
  /// On-demand calibration times (seconds of the recording); NaN: hands-free.
  double calibrate_at = std::numeric_limits<double>::quiet_NaN();
  double arms_down_at = std::numeric_limits<double>::quiet_NaN();
};

/// The recording's sensors against the database's set: warnings for sensors the set lacks and
/// for sensors of the set without rows; the mask of present sensors into *present. False (with
/// the message printed) when the set's first sensor is missing.
bool check_recording_sensors(const std::string& path, const sparsecap::replay::Recording& recording,
                             const sparsecap::SensorSet& set, std::uint32_t* present) {
  const std::vector<int> mapping = sparsecap::replay::map_sensors(recording, set);
  *present = 0;
  for (std::size_t i = 0; i < mapping.size(); ++i) *present |= mapping[i] >= 0 ? 1u << i : 0u;
  std::string set_names;
  for (int i = 0; i < set.count; ++i)
    set_names += std::string(i > 0 ? ", " : "") + std::string(set.sensors[static_cast<std::size_t>(i)].name_view());
  for (const std::string& name : recording.sensors) {
    if (set.find(name) < 0) {
      std::fprintf(
          stderr,
          "sparsecap replay: %s: warning: sensor '%s' is not in the database's set (%s); its rows are ignored\n",
          path.c_str(), name.c_str(), set_names.c_str());
    }
  }
  for (std::size_t i = 0; i < mapping.size(); ++i) {
    if (mapping[i] < 0 && i > 0) {
      std::fprintf(stderr, "sparsecap replay: %s: warning: no rows for sensor '%s': it is not tracked in any step\n",
                   path.c_str(), set.sensors[i].name_view().data());
    }
  }
  if ((*present & 1u) == 0) {
    std::fprintf(stderr, "sparsecap replay: %s has no '%s' sensor; the database's first sensor is required\n",
                 path.c_str(), set.sensors[0].name_view().data());
    return false;
  }
  return true;
}

/// Every calibrated frame through the reconstructor, at the performer's size: the poses, or
/// false (printed) when the first frame fails; a later failure repeats the pose before.
bool reconstruct_session(const std::string& path, const sparsecap::replay::CalibratedSession& session,
                         sparsecap::Reconstructor& reconstructor, std::vector<sparsecap::Pose>* poses,
                         std::uint64_t* failures) {
  poses->reserve(session.frames.size());
  sparsecap::ReconstructedFrame out;
  for (const sparsecap::SensorFrame& frame : session.frames) {
    if (reconstructor.step(frame, &out) != sparsecap::Result::ok) {
      if (poses->empty()) {
        std::fprintf(stderr, "sparsecap replay: %s: reconstruction failed at t = %.4f s\n", path.c_str(), frame.time_s);
        return false;
      }
      ++*failures;
      poses->push_back(poses->back());
      continue;
    }
    poses->push_back(out.pose);
    session.calibration.to_performer_size(&poses->back());
  }
  return true;
}

int replay(const ReplayArgs& a) {
  using namespace sparsecap;
  if (const std::string why = live::check_mark(a.mark); !why.empty()) {
    std::fprintf(stderr, "sparsecap replay: --mark: %s\n", why.c_str());
    return 1;
  }
  platform::Database db;
  if (const std::string why = platform::open_database(a.db, &db); !why.empty()) {
    std::fprintf(stderr, "sparsecap replay: %s: %s\n", a.db.c_str(), why.c_str());
    return 1;
  }
  const replay::RecordingReadResult read = replay::read_recording_file(a.sensors);
  if (!read.ok()) {
    std::fprintf(stderr, "sparsecap replay: %s\n", read.error->format(a.sensors).c_str());
    return 1;
  }
  SensorSet set;
  Skeleton skeleton;
  if (db.view().load_sensor_set(&set) != Result::ok || db.view().load_skeleton(&skeleton) != Result::ok) {
    std::fprintf(stderr, "sparsecap replay: %s: no skeleton or sensor set\n", a.db.c_str());
    return 1;
  }
  std::uint32_t present = 0;
  if (!check_recording_sensors(a.sensors, read.recording, set, &present)) return 1;
  if (std::isfinite(a.arms_down_at) && !std::isfinite(a.calibrate_at)) {
    std::fprintf(stderr, "sparsecap replay: --arms-down-at needs --calibrate-at (the T-pose's time)\n");
    return 1;
  }
  std::string why;
  std::uint64_t rejected = 0;
  const auto session =
      replay::calibrate_session(db.view(), replay::to_tracker_frames(read.recording, set, &rejected), &why,
                                platform::detector_options_for_mark(a.mark), {a.calibrate_at, a.arms_down_at});
  if (!session) {
    std::fprintf(stderr, "sparsecap replay: %s: %s\n", a.sensors.c_str(), why.c_str());
    return 1;
  }
  ReconstructorConfig config;
  if (!platform::reconstructor_config(db.view(), {a.method, a.k, !a.no_filter, !a.no_ik, present}, &config, &why)) {
    std::fprintf(stderr, "sparsecap replay: %s\n", why.c_str());
    return 1;
  }
  config.input_filter = (config.input_filter || a.input_filter) && !a.no_input_filter;
  Reconstructor reconstructor;
  if (const std::string failed = platform::start_reconstructor(db.view(), config, &reconstructor); !failed.empty()) {
    std::fprintf(stderr, "sparsecap replay: %s\n", failed.c_str());
    return 1;
  }
  std::vector<Pose> poses;
  std::uint64_t failures = 0;
  if (!reconstruct_session(a.sensors, *session, reconstructor, &poses, &failures)) return 1;
  Skeleton room_skeleton = skeleton;
  room_skeleton.scale(session->calibration.scale);
  const auto& steps = read.recording.steps;
  const replay::StepTiming timing = replay::step_timing(read.recording);
  const double frame_time = timing.median_step_s > 0.0 ? timing.median_step_s : 1.0 / 60.0;
  if (const auto e = platform::write_bvh_take(a.out, room_skeleton, frame_time, poses)) {
    std::fprintf(stderr, "sparsecap replay: %s\n", e->format(a.out).c_str());
    return 1;
  }
  std::printf("replayed %s: %zu steps at %.2f Hz, calibrated at %.2f s (scale %.3f), method %s -> %s\n",
              a.sensors.c_str(), steps.size(), 1.0 / frame_time, session->calibrated_at_s, session->calibration.scale,
              method_name(config.method), a.out.c_str());
  if (const std::string pivots = platform::describe_arms_down_hold(session->quality); !pivots.empty()) {
    std::printf("replay: %s\n", pivots.c_str());
  }
  if (timing.gaps > 0) {
    std::printf(
        "replay: %d gaps (steps longer than %.0fx the median %.4f s), the longest %.3f s ending at t = %.3f s; "
        "the take plays them at the frame time\n",
        timing.gaps, replay::StepTiming::kGapFactor, timing.median_step_s, timing.longest_step_s,
        timing.longest_step_end_s);
  }
  std::printf(
      "replay: summary: steps=%zu frame_time_s=%.9g gaps=%d longest_step_s=%.6g rejected_samples=%llu "
      "reconstruct_failures=%llu\n",
      steps.size(), frame_time, timing.gaps, timing.longest_step_s, static_cast<unsigned long long>(rejected),
      static_cast<unsigned long long>(failures));
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"sparsecap: full-body capture from sparse trackers"};
  app.require_subcommand(1);
  int exit_status = 0;
  sparsecap::app::add_run_command(app, &exit_status);
  auto a = std::make_shared<ReplayArgs>();
  CLI::App* cmd = app.add_subcommand("replay", "Reconstruct a tracker recording (CSV) into a BVH take");
  cmd->add_option("--db", a->db, "Database blob")->required();
  cmd->add_option("--sensors", a->sensors,
                  "Recording: t,sensor,px,py,pz,qw,qx,qy,qz,tracked (docs/recording-format.md)")
      ->required();
  cmd->add_option("--out", a->out, "BVH file to write")->required();
  cmd->add_option(
      "--method", a->method,
      "auto (default: krr on a blob with the global model, else kcca), ik, nn, blend, linear, kcca, kcca-global, krr");
  cmd->add_option("--k", a->k, "Neighbours per frame")->check(CLI::Range(1, 32));
  cmd->add_flag("--no-filter", a->no_filter, "Disable the temporal filter");
  cmd->add_flag("--input-filter", a->input_filter,
                "Kalman-filter each sensor before features and IK (default with auto)");
  cmd->add_flag("--no-input-filter", a->no_input_filter, "Raw sensor samples (the paper's pipeline)");
  cmd->add_option("--mark", a->mark,
                  "The T-pose was held on a surveyed mark: YAW_DEG,X,Y,Z[,SCALE] (the calibration frame psi and b; "
                  "sparsecap-tool eval prints it); default: fit the frame from the T-pose alone")
      ->delimiter(',');
  cmd->add_flag("--no-ik", a->no_ik, "Disable the limb IK");
  cmd->add_option(
         "--calibrate-at", a->calibrate_at,
         "Calibrate on demand: from the still T-pose that ends at or after T seconds (default: the first T-pose "
         "hold the detector finds)")
      ->check(CLI::Range(0.0, 1e9));
  cmd->add_option(
         "--arms-down-at", a->arms_down_at,
         "With --calibrate-at: use the arms-down hold that holds T seconds (default: the newest before the T-pose)")
      ->check(CLI::Range(0.0, 1e9));
  cmd->callback([a, &exit_status] { exit_status = replay(*a); });
  // No exception leaves main: the readers report FILE: reason themselves; anything else is
  // reported here, never an abort.
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "sparsecap: %s\n", e.what());
    return 1;
  } catch (...) {
    std::fprintf(stderr, "sparsecap: unexpected error\n");
    return 1;
  }
  return exit_status;
}
