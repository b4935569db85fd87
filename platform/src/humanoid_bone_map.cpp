#include "sparsecap/platform/humanoid_bone_map.h"

namespace sparsecap::platform {

const std::vector<HumanoidBoneMap>& family_bone_maps() {
  static const std::vector<HumanoidBoneMap> kMaps = {
      {"cmu-daz",
       {{"hip", "Hips"},
        {"abdomen", "Spine"},
        {"chest", "Chest"},
        {"neck", "Neck"},
        {"head", "Head"},
        {"lCollar", "LeftShoulder"},
        {"lShldr", "LeftUpperArm"},
        {"lForeArm", "LeftLowerArm"},
        {"lHand", "LeftHand"},
        {"rCollar", "RightShoulder"},
        {"rShldr", "RightUpperArm"},
        {"rForeArm", "RightLowerArm"},
        {"rHand", "RightHand"},
        {"lThigh", "LeftUpperLeg"},
        {"lShin", "LeftLowerLeg"},
        {"lFoot", "LeftFoot"},
        {"rThigh", "RightUpperLeg"},
        {"rShin", "RightLowerLeg"},
        {"rFoot", "RightFoot"}}},
      {"cmu-iclone",
       {{"CC_Base_Hip", "Hips"},
        {"CC_Base_Spine01", "Spine"},
        {"CC_Base_Spine02", "Chest"},
        {"CC_Base_NeckTwist01", "Neck"},
        {"CC_Base_Head", "Head"},
        {"CC_Base_L_Clavicle", "LeftShoulder"},
        {"CC_Base_L_Upperarm", "LeftUpperArm"},
        {"CC_Base_L_Forearm", "LeftLowerArm"},
        {"CC_Base_L_Hand", "LeftHand"},
        {"CC_Base_R_Clavicle", "RightShoulder"},
        {"CC_Base_R_Upperarm", "RightUpperArm"},
        {"CC_Base_R_Forearm", "RightLowerArm"},
        {"CC_Base_R_Hand", "RightHand"},
        {"CC_Base_L_Thigh", "LeftUpperLeg"},
        {"CC_Base_L_Calf", "LeftLowerLeg"},
        {"CC_Base_L_Foot", "LeftFoot"},
        {"CC_Base_R_Thigh", "RightUpperLeg"},
        {"CC_Base_R_Calf", "RightLowerLeg"},
        {"CC_Base_R_Foot", "RightFoot"}}},
      {"cmu-hahne-mb",
       {{"Hips", "Hips"},
        {"Spine", "Spine"},
        {"Spine1", "Chest"},
        {"Neck", "Neck"},
        {"Head", "Head"},
        {"LeftShoulder", "LeftShoulder"},
        {"LeftArm", "LeftUpperArm"},
        {"LeftForeArm", "LeftLowerArm"},
        {"LeftHand", "LeftHand"},
        {"RightShoulder", "RightShoulder"},
        {"RightArm", "RightUpperArm"},
        {"RightForeArm", "RightLowerArm"},
        {"RightHand", "RightHand"},
        {"LeftUpLeg", "LeftUpperLeg"},
        {"LeftLeg", "LeftLowerLeg"},
        {"LeftFoot", "LeftFoot"},
        {"RightUpLeg", "RightUpperLeg"},
        {"RightLeg", "RightLowerLeg"},
        {"RightFoot", "RightFoot"}}},
      {"cmu-hahne-max",
       {{"Hips", "Hips"},
        {"Chest", "Spine"},
        {"Chest2", "Chest"},
        {"Neck", "Neck"},
        {"Head", "Head"},
        {"LeftCollar", "LeftShoulder"},
        {"LeftShoulder", "LeftUpperArm"},
        {"LeftElbow", "LeftLowerArm"},
        {"LeftWrist", "LeftHand"},
        {"RightCollar", "RightShoulder"},
        {"RightShoulder", "RightUpperArm"},
        {"RightElbow", "RightLowerArm"},
        {"RightWrist", "RightHand"},
        {"LeftHip", "LeftUpperLeg"},
        {"LeftKnee", "LeftLowerLeg"},
        {"LeftAnkle", "LeftFoot"},
        {"RightHip", "RightUpperLeg"},
        {"RightKnee", "RightLowerLeg"},
        {"RightAnkle", "RightFoot"}}},
      // CMU's own ASF/AMC skeleton (tools/asf_amc.h: a joint at its bone's start, so lwrist is
      // the wrist); the same joints as Hahne's MotionBuilder-friendly conversion.
      {"cmu-asf",
       {{"root", "Hips"},
        {"upperback", "Spine"},
        {"thorax", "Chest"},
        {"lowerneck", "Neck"},
        {"head", "Head"},
        {"lclavicle", "LeftShoulder"},
        {"lhumerus", "LeftUpperArm"},
        {"lradius", "LeftLowerArm"},
        {"lwrist", "LeftHand"},
        {"rclavicle", "RightShoulder"},
        {"rhumerus", "RightUpperArm"},
        {"rradius", "RightLowerArm"},
        {"rwrist", "RightHand"},
        {"lfemur", "LeftUpperLeg"},
        {"ltibia", "LeftLowerLeg"},
        {"lfoot", "LeftFoot"},
        {"rfemur", "RightUpperLeg"},
        {"rtibia", "RightLowerLeg"},
        {"rfoot", "RightFoot"}}},
  };
  return kMaps;
}

const HumanoidBoneMap& bone_map_for(const Skeleton& skeleton) {
  const HumanoidBoneMap* best = &family_bone_maps().front();
  int best_count = 0;
  for (const HumanoidBoneMap& map : family_bone_maps()) {
    int count = 0;
    for (const auto& entry : map.bones) count += skeleton.find(entry.first) != kNoJoint ? 1 : 0;
    if (count > best_count) {
      best = &map;
      best_count = count;
    }
  }
  return *best;
}

}  // namespace sparsecap::platform
