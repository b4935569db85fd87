#include "sparsecap/eval/simulated_take.h"

#include <cstdio>
#include <optional>
#include <stdexcept>

#include "sparsecap/bake/motion_ops.h"
#include "sparsecap/platform/calibration_report.h"
#include "sparsecap/replay/session.h"

namespace sparsecap::eval {

bool parse_calibration_protocol(const std::string& text, CalibrationProtocol* out) {
  for (const CalibrationProtocol p :
       {CalibrationProtocol::kFree, CalibrationProtocol::kMark, CalibrationProtocol::kMarkKnownScale}) {
    if (text == to_string(p)) {
      *out = p;
      return true;
    }
  }
  return false;
}

const char* to_string(CalibrationProtocol protocol) {
  switch (protocol) {
    case CalibrationProtocol::kFree: return "free";
    case CalibrationProtocol::kMark: return "mark";
    case CalibrationProtocol::kMarkKnownScale: return "mark-known-scale";
  }
  return "?";
}

EvalTake simulated_take(const BlobView& blob, const sim::SimulationSource& source, double rate_hz,
                        const sim::SimulationOptions& options, std::string name, std::string set_name,
                        sim::Recording* out_recording, CalibrationProtocol protocol,
                        const CalibrationOptions& calibration) {
  SensorSet set;
  if (blob.load_sensor_set(&set) != Result::ok) throw std::runtime_error(name + ": the blob has no sensor set");
  const std::vector<Pose> motion = bake::resample(source.motion, source.rate_hz, rate_hz);
  const bool on_mark = protocol != CalibrationProtocol::kFree;
  sim::SimulationOptions sim_options = options;
  sim_options.tpose_on_mark = sim_options.tpose_on_mark || on_mark;
  // A clip without a T-pose frame (cmu-daz/014/14_37) is played by a performer who holds the
  // family's T-pose, which the blob carries (shared/mocap/README.md), where the motion starts.
  std::optional<Pose> hold = source.tpose;
  Pose database_tpose;
  if (!hold && blob.load_calibration_pose(&database_tpose) == Result::ok &&
      database_tpose.joint_count == source.skeleton.joint_count() && !motion.empty()) {
    database_tpose.local_translations[0] = motion.front().local_translations[0];
    hold = database_tpose;
  }
  const sim::Simulation simulation =
      sim::simulate(source.skeleton, hold ? &*hold : nullptr, motion, rate_hz, set, sim_options);
  TPoseDetectorOptions detector;
  detector.calibration = calibration;
  if (on_mark) {
    detector.use_mark = true;
    detector.mark = sim::mark_frame(
        simulation.truth.room, protocol == CalibrationProtocol::kMarkKnownScale ? simulation.truth.body_scale : 0.0f);
    detector.calibration.center_tpose_horizontally = true;
  }
  if (on_mark) {
    // What `sparsecap replay --mark` needs to calibrate the written recording the same way.
    std::printf("eval: %s: mark %.4f,%.5f,%.5f,%.5f%s\n", name.c_str(),
                double{radians_to_degrees(detector.mark.facing_yaw_rad)}, double{detector.mark.translation.x()},
                double{detector.mark.translation.y()}, double{detector.mark.translation.z()},
                detector.mark.scale > 0.0f ? ("," + std::to_string(detector.mark.scale)).c_str() : "");
  }
  std::string why;
  const auto session =
      replay::calibrate_session(blob, sim::to_tracker_frames(simulation.recording, set), &why, detector);
  if (!session) throw std::runtime_error(name + ": " + why);
  const Calibration& cal = session->calibration;
  std::printf("eval: %s: calibrated at %.2f s against T-pose %d: body scale %.4f (simulated %.4f)\n", name.c_str(),
              session->calibrated_at_s, session->calibration_pose_index, double{cal.scale},
              double{simulation.truth.body_scale});
  if (const std::string pivots = platform::describe_arms_down_hold(session->quality); !pivots.empty()) {
    std::printf("eval: %s: %s\n", name.c_str(), pivots.c_str());
  }
  std::printf("eval: %s: %s\n", name.c_str(), platform::describe_own_tpose(session->quality).c_str());
  const Transform cal_from_model = cal.model_from_tracker * simulation.truth.tracker_from_model;
  const float inv_scale = 1.0f / cal.scale;

  EvalTake take;
  take.name = std::move(name);
  take.set_name = std::move(set_name);
  take.rate_hz = rate_hz;
  take.frames = session->frames;
  take.first_scored = static_cast<std::size_t>(simulation.truth.motion_start_step());
  take.truth.reserve(simulation.truth.poses.size());
  for (const Pose& p : simulation.truth.poses) {
    FrameJoints joints = frame_joints(simulation.truth.performer_skeleton, p);
    for (Vec3& position : joints.world_positions) position = (cal_from_model * position) * inv_scale;
    joints.local_rotations[0] = (cal_from_model.rotation * joints.local_rotations[0]).normalized();
    take.truth.push_back(std::move(joints));
  }
  if (out_recording != nullptr) *out_recording = simulation.recording;
  return take;
}

}  // namespace sparsecap::eval
