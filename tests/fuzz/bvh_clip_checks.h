// What the clip readers' fuzz targets (BVH, ASF/AMC) check on a clip they accepted: it converts
// to a skeleton and its first poses in its units, and writes and reads back as BVH to the same
// clip. Aborts (a finding) otherwise.
#pragma once

#include <string>

#include "fuzz_support.h"
#include "sparsecap/tools/bvh.h"
#include "sparsecap/tools/bvh_pose.h"

namespace sparsecap::fuzz {

inline void require_clip_converts_and_round_trips(const tools::BvhClip& clip, float metres_per_unit) {
  Skeleton skeleton;
  require(succeeded(tools::bvh_to_skeleton(clip, metres_per_unit, skeleton)));
  Pose pose;
  for (int f = 0; f < clip.frame_count && f < 4; ++f) {
    require(succeeded(tools::bvh_frame_to_pose(clip, f, metres_per_unit, pose)));
  }
  std::string written;
  require(!tools::write_bvh(clip, written).has_value());
  const tools::BvhReadResult again = tools::read_bvh(written);
  require(again.ok());
  require(again.clip.joints.size() == clip.joints.size() && again.clip.motion == clip.motion);
}

}  // namespace sparsecap::fuzz
