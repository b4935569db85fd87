// Retargeting at bake time (docs/retargeting.md): clips of other bodies
// become poses of the database's one canonical skeleton before anything else of the bake sees
// them. Host-side: allocates freely; failures throw BakeError (bake.h) naming the clip and the
// first joint that differs.
#pragma once

#include <filesystem>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "sparsecap/bake/calibration_tpose.h"
#include "sparsecap/core/pose.h"
#include "sparsecap/core/skeleton.h"

namespace sparsecap::bake {

/// How the joints of two skeletons correspond: lines "JOINT BONE" or "JOINT = BONE" (blank
/// lines and '#' comments ignored), BONE a name common to every skeleton that uses the map
/// (Unity HumanBodyBones, the names of the VMC bone map: `[vmc] bones` of docs/run.md takes the
/// same pairs). Two joints correspond when they map to the same bone. One file may list the
/// joints of several skeletons.
struct JointMap {
  std::vector<std::pair<std::string, std::string>> entries;
  /// The bone of joint, or "" when the map does not name it.
  std::string_view bone_of(std::string_view joint) const;
  /// The built-in map of the shared family whose joints the skeleton has (cmu-daz, cmu-iclone,
  /// cmu-hahne's two skeletons; platform/humanoid_bone_map.h, the VMC sender's default maps).
  static JointMap builtin_for(const Skeleton& skeleton);
};

/// Parses a joint map; BakeError naming origin and the line for a line that is not two names or
/// a joint listed twice.
JointMap parse_joint_map(std::string_view text, const std::string& origin);
/// Reads and parses a joint map file; BakeError when it cannot be read or parsed.
JointMap read_joint_map(const std::filesystem::path& file);

/// "" when clip has canonical's hierarchy, allowing extra joints above canonical's root (a
/// chain of single-child joints such as iClone's RL_BoneRoot, folded into the root); otherwise
/// what differs, naming the first joint (in canonical order) that does.
std::string hierarchy_difference(const Skeleton& canonical, const Skeleton& clip);

/// The skeleton from its first joint with other than one child (the hips): single-child joints
/// above it (iClone's RL_BoneRoot) are dropped, the new root's rest offset being its rest
/// position. The skeleton itself when its root has several children (cmu-daz, cmu-hahne).
Skeleton without_root_chain(const Skeleton& skeleton);

/// Sum of the rest offset lengths from joint end up to (not including) the root: the leg length
/// when end is an ankle.
float chain_length(const Skeleton& skeleton, JointIndex end);

/// Turns poses of one clip skeleton into poses of the canonical skeleton.
///
/// Same hierarchy (hierarchy_difference is ""): every joint keeps its local rotation exactly
/// (joints folded above the root compose into the root's rotation); the root's translation is
/// scaled by scale() = canonical leg length / clip leg length (the left ankle's chain_length),
/// so feet that stand on the floor keep their contacts; other translations are the canonical
/// rest offsets.
///
/// Another hierarchy, through a joint map: each canonical joint takes the world rotation of its
/// corresponding clip joint relative to the clip's T-pose, W_c = W_s W_s,T^-1 W_c,T, so that
/// bones point the same way as in the clip; canonical joints without a counterpart keep their
/// T-pose rotation relative to their parent. The root's translation is scaled by the ratio of
/// the roots' heights above the ankle in the two T-poses (the legs' bones need not add up alike).
class Retargeter {
 public:
  /// Plans the mapping of clip onto canonical. canonical_map, clip_map: the joint maps of the two
  /// skeletons (often one file for both); null: same hierarchy only.
  /// canonical_tpose and clip_tpose are needed for another hierarchy (may be null otherwise).
  /// canonical_ankle: the canonical joint the leg length is measured to. Throws BakeError with
  /// "clip_name: ..." when the hierarchies differ and no map relates them, or a map leaves the
  /// canonical root or the ankle without a counterpart.
  Retargeter(const Skeleton& canonical, const Skeleton& clip, const JointMap* canonical_map, const JointMap* clip_map,
             const Pose* canonical_tpose, const Pose* clip_tpose, JointIndex canonical_ankle,
             const std::string& clip_name);

  /// The canonical pose of one clip pose.
  Pose apply(const Pose& clip_pose) const;

  float scale() const { return scale_; }
  /// Largest relative difference of a corresponding bone's length from the canonical one (bones
  /// of at least 1 cm), before and after scaling by scale().
  float bone_spread() const { return bone_spread_; }
  float bone_spread_scaled() const { return bone_spread_scaled_; }
  /// True when the clip needed the joint map (another hierarchy).
  bool through_map() const { return through_map_; }
  /// Joints folded above the root (0 for the same layout).
  int folded_root_joints() const { return folded_; }

 private:
  const Skeleton* canonical_ = nullptr;
  const Skeleton* clip_ = nullptr;
  std::vector<JointIndex> source_;  // per canonical joint: its clip joint or kNoJoint
  std::vector<Quat> clip_tpose_world_inverse_, canonical_tpose_world_, canonical_tpose_local_;
  float scale_ = 1.0f, bone_spread_ = 0.0f, bone_spread_scaled_ = 0.0f;
  bool through_map_ = false;
  int folded_ = 0;
};

/// The mean of skeletons of one hierarchy (the first's joints, names and End Sites; every rest
/// and End Site offset averaged). BakeError when one's hierarchy differs from the first's.
Skeleton mean_skeleton(const std::vector<Skeleton>& skeletons, const std::vector<std::string>& names);

}  // namespace sparsecap::bake
