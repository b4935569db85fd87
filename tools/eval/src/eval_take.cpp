#include "sparsecap/eval/eval_take.h"

#include "sparsecap/core/forward_kinematics.h"

namespace sparsecap::eval {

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
