// The project's own performer: one humanoid skeleton and the seeded smooth motion it plays,
// for `sparsecap-tool synth-clip`, the suites that need a body (calibration, IK) and the
// synthetic database of the suites that run without ../shared. Host-side: allocates, throws.
#pragma once

#include <cstdint>
#include <filesystem>
#include <vector>

#include "sparsecap/core/pose.h"
#include "sparsecap/core/sensor_set.h"
#include "sparsecap/core/skeleton.h"

namespace sparsecap::sim {

struct HumanoidOptions {
  /// Adds four fingers per hand (a two-segment thumb, three three-segment fingers,
  /// lFinger00...) and a toe per foot (lToe): 43 joints instead of 19.
  bool fingers_and_toes = false;
};

/// A 19-joint humanoid with the cmu-daz joint names (hip, abdomen, chest, neck, head; l/r
/// Collar, Shldr, ForeArm, Hand, Thigh, Shin, Foot), so the cmu-daz sensor preset and VMC map
/// apply: 1.75 m tall in metres, Y up, facing +Z, left hand towards +X, feet on the floor; its
/// rest pose is a T-pose. Joints in that order, each side left then right.
Skeleton synth_humanoid(const HumanoidOptions& options = {});

/// The five-sensor set of the presets on a synth_humanoid: pelvis (hip), lhand, rhand,
/// lankle (lFoot), rankle (rFoot); the pelvis faces +Z. Throws std::runtime_error for a
/// skeleton without those joints.
SensorSet humanoid_sensor_set(const Skeleton& skeleton);

struct HumanoidMotionOptions {
  double seconds = 30.0;
  double fps = 60.0;
  std::uint64_t seed = 1;
};

/// Seeded smooth motion of a synth_humanoid: frame 0 is the rest pose (the T-pose), blended
/// over the first second into stepping in place, arm swings and reaches, knee bends, torso
/// turns and leans (sums of sinusoids with random frequencies and phases). seconds * fps + 1
/// frames; the same seed gives the same poses.
std::vector<Pose> humanoid_motion(const Skeleton& skeleton, const HumanoidMotionOptions& options);

/// Writes humanoid_motion of synth_humanoid() as a BVH clip in centimetres at options.fps
/// (frame 0: the T-pose); the frame count. Throws std::runtime_error naming the file when it
/// cannot be written.
int write_humanoid_clip(const std::filesystem::path& path, const HumanoidMotionOptions& options);

}  // namespace sparsecap::sim
