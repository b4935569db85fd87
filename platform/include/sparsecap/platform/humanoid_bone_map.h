// The joint -> humanoid bone (Unity HumanBodyBones) maps of the shared skeleton families: the
// VMC sender's default bone map (../shared/docs/interop.md) and the bake's built-in joint map
// (tools/bake/retarget.h), which relates skeletons through the bones they share.
#pragma once

#include <string>
#include <utility>
#include <vector>

#include "sparsecap/core/skeleton.h"

namespace sparsecap::platform {

struct HumanoidBoneMap {
  const char* family;  ///< "cmu-daz", "cmu-iclone", "cmu-hahne-mb", "cmu-hahne-max", "cmu-asf"
  std::vector<std::pair<std::string, std::string>> bones;  ///< joint name -> HumanBodyBones name
};

/// Every family's map, cmu-daz first.
const std::vector<HumanoidBoneMap>& family_bone_maps();

/// The family map naming most of the skeleton's joints (cmu-daz's on a tie or when none names
/// any).
const HumanoidBoneMap& bone_map_for(const Skeleton& skeleton);

}  // namespace sparsecap::platform
