#include "sparsecap/take_check/take_accuracy.h"

#include <algorithm>
#include <limits>
#include <numeric>
#include <stdexcept>

#include "sparsecap/core/forward_kinematics.h"
#include "sparsecap/live/vmc_sender.h"
#include "sparsecap/platform/humanoid_bone_map.h"
#include "sparsecap/tools/bvh.h"
#include "sparsecap/tools/bvh_pose.h"

namespace sparsecap::take_check {

BodyJoints body_joints(const Skeleton& skeleton) {
  BodyJoints m;
  std::vector<int> listed(static_cast<std::size_t>(skeleton.joint_count()), -1);
  const auto& map = platform::bone_map_for(skeleton).bones;
  for (JointIndex j = 0; j < skeleton.joint_count(); ++j) {
    for (const auto& [joint, bone] : map) {
      if (skeleton.name(j) != joint) continue;
      int parent = -1;
      for (JointIndex a = skeleton.parent(j); a >= 0 && parent < 0; a = skeleton.parent(a))
        parent = listed[static_cast<std::size_t>(a)];
      listed[static_cast<std::size_t>(j)] = static_cast<int>(m.bones.size());
      m.bones.push_back(bone);
      m.joints.push_back(j);
      m.parent.push_back(parent);
    }
  }
  return m;
}

PelvisFramePositions in_pelvis_frame(const std::vector<Transform>& world) {
  const Transform pelvis_from_world = world.front().inverse();
  PelvisFramePositions out;
  for (const Transform& t : world) out.push_back(pelvis_from_world * t.translation);
  return out;
}

PelvisFramePositions positions_of_pose(const Skeleton& skeleton, const BodyJoints& joints, const Pose& pose) {
  std::vector<Transform> world(static_cast<std::size_t>(skeleton.joint_count()));
  ForwardKinematicsJob fk{&skeleton, &pose, world};
  if (fk.run() != Result::ok) throw std::runtime_error("forward kinematics failed: pose and skeleton differ");
  std::vector<Transform> listed;
  for (JointIndex j : joints.joints) listed.push_back(world[static_cast<std::size_t>(j)]);
  return in_pelvis_frame(listed);
}

std::vector<double> track_clip_errors(const std::vector<PelvisFramePositions>& clip,
                                      const std::vector<PelvisFramePositions>& received,
                                      std::vector<int>* out_matched_frames) {
  auto error = [&](std::size_t f, const PelvisFramePositions& r) {
    double sum = 0.0;
    for (std::size_t j = 0; j < r.size(); ++j) sum += static_cast<double>((clip[f][j] - r[j]).norm());
    return sum / static_cast<double>(r.size());
  };
  std::vector<double> errors;
  if (out_matched_frames != nullptr) out_matched_frames->clear();
  if (clip.empty()) return errors;
  std::size_t at = 0;
  const long n = static_cast<long>(clip.size());
  for (std::size_t i = 0; i < received.size(); ++i) {
    double best = std::numeric_limits<double>::infinity();
    std::size_t best_f = at;
    const long from = i == 0 ? 0 : static_cast<long>(at) - 2;
    const long to = i == 0 ? n - 1 : static_cast<long>(at) + 6;
    for (long k = from; k <= to; ++k) {
      const auto f = static_cast<std::size_t>(((k % n) + n) % n);
      const double e = error(f, received[i]);
      if (e < best) {
        best = e;
        best_f = f;
      }
    }
    at = best_f;
    errors.push_back(best);
    if (out_matched_frames != nullptr) out_matched_frames->push_back(static_cast<int>(best_f));
  }
  return errors;
}

std::vector<PelvisFramePositions> bvh_positions(const std::filesystem::path& path, bool trust_frame_lines) {
  tools::BvhReadOptions options;
  options.trust_frame_lines = trust_frame_lines;
  const tools::BvhReadResult read = tools::read_bvh_file(path, options);
  if (!read.ok()) throw std::runtime_error(read.error->format(path.string()));
  Skeleton skeleton;
  if (tools::bvh_to_skeleton(read.clip, 0.01f, skeleton) != Result::ok)
    throw std::runtime_error(path.string() + ": unusable skeleton");
  const BodyJoints joints = body_joints(skeleton);
  if (joints.joints.empty() || joints.parent.front() != -1)
    throw std::runtime_error(path.string() +
                             ": no body joints of a known skeleton family (platform/humanoid_bone_map.h)");
  std::vector<PelvisFramePositions> out;
  Pose pose;
  for (int f = 0; f < read.clip.frame_count; ++f) {
    if (tools::bvh_frame_to_pose(read.clip, f, 0.01f, pose) != Result::ok)
      throw std::runtime_error(path.string() + ": bad frame");
    out.push_back(positions_of_pose(skeleton, joints, pose));
  }
  return out;
}

namespace {
double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0.0 : v[v.size() / 2];
}
double mean(const std::vector<double>& v) {
  return v.empty() ? 0.0 : std::accumulate(v.begin(), v.end(), 0.0) / static_cast<double>(v.size());
}
}  // namespace

TakeAccuracy summarize(const std::vector<double>& errors, const std::vector<int>& matched) {
  TakeAccuracy a;
  std::vector<double> motion;
  for (std::size_t i = 0; i < errors.size() && i < matched.size(); ++i) {
    if (matched[i] > 10) motion.push_back(errors[i]);
  }
  a.frames = static_cast<int>(errors.size());
  a.motion_frames = static_cast<int>(motion.size());
  a.median_m = median(errors);
  a.mean_m = mean(errors);
  a.motion_median_m = median(motion);
  a.motion_mean_m = mean(motion);
  return a;
}

}  // namespace sparsecap::take_check
