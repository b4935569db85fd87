#include "evaluate.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>

#include "sparsecap/core/forward_kinematics.h"
#include "sparsecap/tools/bvh.h"
#include "sparsecap/tools/bvh_pose.h"

namespace sparsecap::eval {

SensorSetup sensor_setup(const SensorSet& set, int count) {
  SensorSetup setup;
  setup.count = count;
  setup.mask = 0;
  // All named sensors, or 0 when the set lacks one.
  const auto all_of = [&](std::initializer_list<const char*> names) {
    std::uint32_t mask = 0;
    for (const char* name : names) {
      const int i = set.find(name);
      if (i < 0) return 0u;
      mask |= 1u << i;
    }
    return mask;
  };
  if (count == 1) {
    // The right hand alone: a blob baked with --sensors rhand (the body is placed from it).
    setup.mask = set.count >= 1 && set.sensors[0].name_view() == "rhand" ? 1u : 0u;
  } else if (count == 2) {
    setup.mask = all_of({"pelvis", "rhand"});
  } else if (count == 3) {
    setup.mask = all_of({"pelvis", "lhand", "rhand"});
  } else if (count == 4) {
    setup.mask = all_of({"pelvis", "lhand", "rhand", "head"});  // the upper body with a head tracker
  } else if (count <= set.count) {
    setup.mask = (1u << count) - 1u;  // the blob's first sensors (5: pelvis, hands, ankles)
  }
  return setup;
}

FrameJoints frame_joints(const Skeleton& skeleton, const Pose& pose) {
  FrameJoints out;
  std::vector<Transform> world(static_cast<std::size_t>(skeleton.joint_count()));
  ForwardKinematicsJob fk{&skeleton, &pose, world};
  if (fk.run() != Result::ok) return out;
  out.world_positions.resize(world.size());
  out.local_rotations.resize(world.size());
  for (std::size_t j = 0; j < world.size(); ++j) {
    out.world_positions[j] = world[j].translation;
    out.local_rotations[j] = pose.local_rotations[j];
  }
  return out;
}

namespace {

double percentile(std::vector<float> values, double q) {
  if (values.empty()) return 0.0;
  const auto i = static_cast<std::size_t>(std::min<double>(static_cast<double>(values.size() - 1),
                                                           std::floor(q * static_cast<double>(values.size()))));
  std::nth_element(values.begin(), values.begin() + static_cast<std::ptrdiff_t>(i), values.end());
  return values[i];
}

std::string safe_file_name(std::string name) {
  for (char& c : name) {
    if (c == '/' || c == ' ' || c == '#') c = '_';
  }
  return name;
}

}  // namespace

std::vector<EvalRow> run_evaluation(const BlobView& blob, const std::vector<EvalTake>& takes,
                                    const EvalRunOptions& options) {
  Skeleton skeleton;
  SensorSet set;
  if (blob.load_skeleton(&skeleton) != Result::ok || blob.load_sensor_set(&set) != Result::ok) return {};
  std::vector<JointIndex> sensor_joints;
  for (int i = 0; i < set.count; ++i) sensor_joints.push_back(set.sensors[static_cast<std::size_t>(i)].joint);
  std::vector<EvalRow> rows;
  for (int count : options.sensor_counts) {
    const SensorSetup setup = sensor_setup(set, count);
    if (setup.mask == 0) {
      std::fprintf(stderr, "eval: no %d-sensor setup with this blob's sensors (1: the right hand alone, a blob baked "
                           "with --sensors rhand; 2: pelvis + rhand; 3: + lhand; 4: + head; 5, 6: the blob's first ones)\n",
                   count);
      continue;
    }
    std::vector<JointIndex> live_joints;
    for (int i = 0; i < set.count; ++i) {
      if ((setup.mask & (1u << i)) != 0) live_joints.push_back(sensor_joints[static_cast<std::size_t>(i)]);
    }
    const MetricJoints joints = default_metric_joints(skeleton, live_joints);
    for (ReconstructionMethod method : options.methods) {
      ReconstructorConfig config = options.base;
      config.method = method;
      config.enabled_sensors = setup.mask;
      Reconstructor reconstructor;
      if (const Result r = reconstructor.init(blob, config); r != Result::ok) {
        std::fprintf(stderr, "eval: method %s with %d sensors cannot start on this blob: %s\n", method_name(method), count,
                     describe(r));
        continue;
      }
      std::map<std::string, std::pair<MetricAccumulator, std::vector<float>>> per_set;
      for (const EvalTake& take : takes) {
        reconstructor.reset();
        std::vector<FrameJoints> predicted, truth;
        std::vector<Pose> poses;
        std::vector<float> times;
        ReconstructedFrame out;
        for (std::size_t f = 0; f < take.frames.size(); ++f) {
          if (reconstructor.step(take.frames[f], &out) != Result::ok) continue;
          poses.push_back(out.pose);
          if (f < take.first_scored) continue;
          predicted.push_back(frame_joints(skeleton, out.pose));
          truth.push_back(take.truth[f]);
          times.push_back(out.times.total_us);
        }
        MetricAccumulator acc;
        acc.add_take(predicted, truth, joints, take.rate_hz);
        EvalRow row{method_name(method), count, take.set_name, take.name, acc.result(),
                    percentile(times, 0.5), percentile(times, 0.99), {}, {}, {}, 0.0};
        for (std::size_t f = 0; f < predicted.size(); ++f) {
          MetricAccumulator one;
          one.add_take({predicted[f]}, {truth[f]}, joints, take.rate_hz);
          row.frame_error_cm.push_back(static_cast<float>(one.result().mpjpe_cm));
          if (options.keep_positions) {
            row.frame_positions.push_back(predicted[f].world_positions);
            row.frame_truth.push_back(truth[f].world_positions);
          }
        }
        row.rate_hz = take.rate_hz;
        rows.push_back(row);
        auto& pooled = per_set[take.set_name];
        pooled.first.merge(acc);
        pooled.second.insert(pooled.second.end(), times.begin(), times.end());
        if (!options.out_dir.empty()) {
          tools::BvhClip clip;
          const auto layout = tools::default_bvh_channel_layout(skeleton);
          if (tools::bvh_from_poses(skeleton, layout, 0.01f, 1.0 / take.rate_hz, poses, clip) == Result::ok) {
            std::filesystem::create_directories(options.out_dir);
            (void)tools::write_bvh_file(std::filesystem::path(options.out_dir) /
                                            (safe_file_name(take.name) + "." + method_name(method) + "." +
                                             std::to_string(count) + ".bvh"),
                                        clip);
          }
        }
      }
      for (auto& [set_name, pooled] : per_set) {
        rows.push_back({method_name(method), count, set_name, "all", pooled.first.result(),
                        percentile(pooled.second, 0.5), percentile(pooled.second, 0.99), {}, {}, {}, 0.0});
      }
    }
  }
  return rows;
}

}  // namespace sparsecap::eval

namespace sparsecap::eval {

EvalTake perfect_sensor_take(const Skeleton& skeleton, const SensorSet& set, const std::vector<Pose>& poses,
                             double rate_hz, std::string name, std::string set_name) {
  EvalTake take;
  take.name = std::move(name);
  take.set_name = std::move(set_name);
  take.rate_hz = rate_hz;
  std::vector<Transform> world(static_cast<std::size_t>(skeleton.joint_count()));
  for (std::size_t f = 0; f < poses.size(); ++f) {
    ForwardKinematicsJob fk{&skeleton, &poses[f], world};
    if (fk.run() != Result::ok) continue;
    SensorFrame frame;
    frame.time_s = static_cast<double>(f) / rate_hz;
    for (int i = 0; i < set.count; ++i) {
      const Transform& t = world[static_cast<std::size_t>(set.sensors[static_cast<std::size_t>(i)].joint)];
      frame.samples[static_cast<std::size_t>(i)] = {t.translation, t.rotation};
      frame.tracked |= 1u << i;
    }
    take.frames.push_back(frame);
    take.truth.push_back(frame_joints(skeleton, poses[f]));
  }
  return take;
}

}  // namespace sparsecap::eval

#include <cstdio>
#include <optional>
#include <stdexcept>

#include "../bake/motion_ops.h"
#include "sparsecap/platform/calibration_report.h"
#include "sparsecap/replay/session.h"

namespace sparsecap::eval {

bool parse_calibration_protocol(const std::string& text, CalibrationProtocol* out) {
  for (const CalibrationProtocol p : {CalibrationProtocol::kFree, CalibrationProtocol::kMark, CalibrationProtocol::kMarkKnownScale}) {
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
  const sim::Simulation simulation = sim::simulate(source.skeleton, hold ? &*hold : nullptr, motion, rate_hz, set, sim_options);
  TPoseDetectorOptions detector;
  detector.calibration = calibration;
  if (on_mark) {
    detector.use_mark = true;
    detector.mark = sim::mark_frame(simulation.truth.room,
                                    protocol == CalibrationProtocol::kMarkKnownScale ? simulation.truth.body_scale : 0.0f);
    detector.calibration.center_tpose_horizontally = true;
  }
  if (on_mark) {
    // What `sparsecap replay --mark` needs to calibrate the written recording the same way.
    std::printf("eval: %s: mark %.4f,%.5f,%.5f,%.5f%s\n", name.c_str(), double{radians_to_degrees(detector.mark.facing_yaw_rad)},
                double{detector.mark.translation.x()}, double{detector.mark.translation.y()},
                double{detector.mark.translation.z()},
                detector.mark.scale > 0.0f ? ("," + std::to_string(detector.mark.scale)).c_str() : "");
  }
  std::string why;
  const auto session = replay::calibrate_session(blob, sim::to_tracker_frames(simulation.recording, set), &why, detector);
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
