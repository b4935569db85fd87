#include "sparsecap/bake/retarget.h"

#include <algorithm>
#include <cmath>
#include <sstream>

#include "sparsecap/bake/bake.h"
#include "sparsecap/platform/humanoid_bone_map.h"
#include "sparsecap/platform/text_file.h"

namespace sparsecap::bake {
namespace {

std::vector<Quat> world_rotations(const Skeleton& skeleton, const Pose& pose) {
  std::vector<Quat> world(static_cast<std::size_t>(skeleton.joint_count()));
  for (JointIndex j = 0; j < skeleton.joint_count(); ++j) {
    const Quat& local = pose.local_rotations[static_cast<std::size_t>(j)];
    const JointIndex p = skeleton.parent(j);
    world[static_cast<std::size_t>(j)] = p < 0 ? local : (world[static_cast<std::size_t>(p)] * local).normalized();
  }
  return world;
}

int depth_of(const Skeleton& skeleton, JointIndex j) {
  int depth = 0;
  for (JointIndex p = skeleton.parent(j); p != kNoJoint; p = skeleton.parent(p)) ++depth;
  return depth;
}

std::string quoted(std::string_view name) { return "'" + std::string(name) + "'"; }

std::string parent_name(const Skeleton& s, JointIndex j) {
  const JointIndex p = s.parent(j);
  return p == kNoJoint ? std::string("none") : quoted(s.name(p));
}

}  // namespace

std::string_view JointMap::bone_of(std::string_view joint) const {
  for (const auto& [j, bone] : entries) {
    if (j == joint) return bone;
  }
  return {};
}

JointMap JointMap::builtin_for(const Skeleton& skeleton) { return {platform::bone_map_for(skeleton).bones}; }

JointMap parse_joint_map(std::string_view text, const std::string& origin) {
  JointMap map;
  std::istringstream lines{std::string(text)};
  std::string line;
  for (int number = 1; std::getline(lines, line); ++number) {
    if (const auto hash = line.find('#'); hash != std::string::npos) line.erase(hash);
    std::replace(line.begin(), line.end(), '=', ' ');
    std::istringstream words(line);
    std::string joint, bone, extra;
    if (!(words >> joint)) continue;
    if (!(words >> bone) || (words >> extra)) {
      throw BakeError(origin + ":" + std::to_string(number) + ": a joint map line is JOINT BONE (or JOINT = BONE)");
    }
    if (!map.bone_of(joint).empty())
      throw BakeError(origin + ":" + std::to_string(number) + ": joint '" + joint + "' is listed twice");
    map.entries.emplace_back(joint, bone);
  }
  if (map.entries.empty()) throw BakeError(origin + ": the joint map names no joint");
  return map;
}

JointMap read_joint_map(const std::filesystem::path& file) {
  std::string text;
  if (const std::optional<tools::TextError> e = platform::read_text_file(file, text)) {
    throw BakeError(file.string() + ": " + e->message);
  }
  return parse_joint_map(text, file.string());
}

std::string hierarchy_difference(const Skeleton& canonical, const Skeleton& clip) {
  const JointIndex root = clip.find(canonical.name(0));
  if (root == kNoJoint) {
    return "the first joint that differs is the root: the clip has no joint " + quoted(canonical.name(0)) +
           " (its root is " + quoted(clip.name(0)) + ")";
  }
  for (JointIndex a = clip.parent(root); a != kNoJoint; a = clip.parent(a)) {
    if (clip.child_count(a) != 1) {
      return "joint " + quoted(clip.name(a)) + " above the root " + quoted(canonical.name(0)) + " has other children";
    }
  }
  const int folded = depth_of(clip, root);
  for (JointIndex c = 0; c < canonical.joint_count(); ++c) {
    const int s = c + folded;
    if (s >= clip.joint_count())
      return "the first joint that differs is " + quoted(canonical.name(c)) + ": the clip lacks it";
    const auto sj = static_cast<JointIndex>(s);
    const bool same_parent =
        c == 0 || (clip.parent(sj) != kNoJoint && clip.name(clip.parent(sj)) == canonical.name(canonical.parent(c)));
    if (clip.name(sj) != canonical.name(c) || !same_parent) {
      return "the first joint that differs is " + quoted(canonical.name(c)) + " (child of " +
             parent_name(canonical, c) + "): the clip has " + quoted(clip.name(sj)) + " (child of " +
             parent_name(clip, sj) + ") there";
    }
  }
  if (clip.joint_count() > canonical.joint_count() + folded) {
    const auto extra = static_cast<JointIndex>(canonical.joint_count() + folded);
    return "the first joint that differs is the clip's extra joint " + quoted(clip.name(extra)) + " (child of " +
           parent_name(clip, extra) + ")";
  }
  return {};
}

Skeleton without_root_chain(const Skeleton& skeleton) {
  JointIndex root = 0;
  Vec3 position = Vec3::Zero();
  while (root + 1 < skeleton.joint_count() && skeleton.child_count(root) == 1 && skeleton.parent(root + 1) == root) {
    position += skeleton.rest_offset(root);
    ++root;
  }
  if (root == 0) return skeleton;
  Skeleton out;
  for (JointIndex j = root; j < skeleton.joint_count(); ++j) {
    const JointIndex parent = j == root ? kNoJoint : static_cast<JointIndex>(skeleton.parent(j) - root);
    const Vec3 offset = j == root ? Vec3(position + skeleton.rest_offset(j)) : skeleton.rest_offset(j);
    if (out.add_joint(skeleton.name(j), parent, offset) != Result::ok) return skeleton;
    if (skeleton.has_end_site(j) &&
        out.set_end_site(static_cast<JointIndex>(j - root), skeleton.end_site_offset(j)) != Result::ok) {
      return skeleton;
    }
  }
  return out;
}

float chain_length(const Skeleton& skeleton, JointIndex end) {
  float length = 0.0f;
  for (JointIndex j = end; j != kNoJoint && skeleton.parent(j) != kNoJoint; j = skeleton.parent(j)) {
    length += skeleton.rest_offset(j).norm();
  }
  return length;
}

namespace {

// chain_length up to `stop` (its own offset excluded).
float chain_length_to(const Skeleton& skeleton, JointIndex end, JointIndex stop) {
  float length = 0.0f;
  for (JointIndex j = end; j != kNoJoint && j != stop; j = skeleton.parent(j)) length += skeleton.rest_offset(j).norm();
  return length;
}

}  // namespace

Retargeter::Retargeter(const Skeleton& canonical, const Skeleton& clip, const JointMap* canonical_map,
                       const JointMap* clip_map, const Pose* canonical_tpose, const Pose* clip_tpose,
                       JointIndex canonical_ankle, const std::string& clip_name)
    : canonical_(&canonical), clip_(&clip) {
  const auto n = static_cast<std::size_t>(canonical.joint_count());
  source_.assign(n, kNoJoint);
  const std::string difference = hierarchy_difference(canonical, clip);
  if (difference.empty()) {
    folded_ = depth_of(clip, clip.find(canonical.name(0)));
    for (std::size_t c = 0; c < n; ++c) source_[c] = static_cast<JointIndex>(static_cast<int>(c) + folded_);
  } else {
    if (canonical_map == nullptr || clip_map == nullptr) {
      throw BakeError(clip_name + ": its hierarchy differs from the database skeleton's: " + difference +
                      "; give --joint-map FILE (or builtin) to say how the joints correspond");
    }
    if (canonical_tpose == nullptr || clip_tpose == nullptr)
      throw BakeError(clip_name + ": retargeting through a joint map needs T-poses");
    through_map_ = true;
    for (JointIndex c = 0; c < canonical.joint_count(); ++c) {
      const std::string_view bone = canonical_map->bone_of(canonical.name(c));
      for (JointIndex s = 0; s < clip.joint_count() && !bone.empty(); ++s) {
        if (clip_map->bone_of(clip.name(s)) == bone) {
          source_[static_cast<std::size_t>(c)] = s;
          break;
        }
      }
    }
    for (JointIndex c : {JointIndex{0}, canonical_ankle}) {
      if (c != kNoJoint && source_[static_cast<std::size_t>(c)] == kNoJoint) {
        throw BakeError(clip_name + ": the joint map gives the database joint " + quoted(canonical.name(c)) +
                        " no counterpart in the clip (" + difference + ")");
      }
    }
    canonical_tpose_world_ = world_rotations(canonical, *canonical_tpose);
    canonical_tpose_local_.assign(canonical_tpose->local_rotations.begin(),
                                  canonical_tpose->local_rotations.begin() + static_cast<std::ptrdiff_t>(n));
    clip_tpose_world_inverse_ = world_rotations(clip, *clip_tpose);
    for (Quat& q : clip_tpose_world_inverse_) q = q.conjugate();
  }
  if (canonical_ankle != kNoJoint) {
    const JointIndex clip_ankle = source_[static_cast<std::size_t>(canonical_ankle)];
    float canonical_leg = chain_length(canonical, canonical_ankle);
    float clip_leg = chain_length_to(clip, clip_ankle, source_[0]);
    if (through_map_) {
      // Bones of other layouts (a hip joint inside the pelvis or below it) do not add up alike:
      // the height of the root above the ankle in the two T-poses is the leg length.
      const auto height = [](const Skeleton& s, const Pose& tpose, JointIndex root, JointIndex ankle) {
        std::vector<Transform> world(static_cast<std::size_t>(s.joint_count()));
        for (JointIndex j = 0; j < s.joint_count(); ++j) {
          const JointIndex p = s.parent(j);
          world[static_cast<std::size_t>(j)] =
              p < 0 ? tpose.local(j) : world[static_cast<std::size_t>(p)] * tpose.local(j);
        }
        return world[static_cast<std::size_t>(root)].translation.y() -
               world[static_cast<std::size_t>(ankle)].translation.y();
      };
      canonical_leg = height(canonical, *canonical_tpose, 0, canonical_ankle);
      clip_leg = height(clip, *clip_tpose, source_[0], clip_ankle);
    }
    if (canonical_leg > 0.0f && clip_leg > 0.0f) scale_ = canonical_leg / clip_leg;
  }
  for (JointIndex c = 1; c < canonical.joint_count(); ++c) {
    const JointIndex s = source_[static_cast<std::size_t>(c)];
    const JointIndex sp = source_[static_cast<std::size_t>(canonical.parent(c))];
    if (s == kNoJoint || sp == kNoJoint || clip.parent(s) != sp) continue;
    const float lc = canonical.rest_offset(c).norm(), ls = clip.rest_offset(s).norm();
    if (lc < 0.01f) continue;
    bone_spread_ = std::max(bone_spread_, std::abs(ls / lc - 1.0f));
    bone_spread_scaled_ = std::max(bone_spread_scaled_, std::abs(ls * scale_ / lc - 1.0f));
  }
}

Pose Retargeter::apply(const Pose& clip_pose) const {
  const Skeleton& canonical = *canonical_;
  const Skeleton& clip = *clip_;
  Pose out = Pose::rest(canonical);
  const JointIndex root = source_[0];
  // The root: the clip root's chain down to the joint that corresponds to the canonical root.
  Transform root_world = clip_pose.local(root);
  for (JointIndex a = clip.parent(root); a != kNoJoint; a = clip.parent(a))
    root_world = clip_pose.local(a) * root_world;
  out.local_translations[0] = root_world.translation * scale_;
  if (!through_map_) {
    out.local_rotations[0] =
        folded_ == 0 ? clip_pose.local_rotations[static_cast<std::size_t>(root)] : root_world.rotation.normalized();
    for (JointIndex c = 1; c < canonical.joint_count(); ++c) {
      out.local_rotations[static_cast<std::size_t>(c)] =
          clip_pose.local_rotations[static_cast<std::size_t>(source_[static_cast<std::size_t>(c)])];
    }
    return out;
  }
  const std::vector<Quat> clip_world = world_rotations(clip, clip_pose);
  std::vector<Quat> world(static_cast<std::size_t>(canonical.joint_count()));
  for (JointIndex c = 0; c < canonical.joint_count(); ++c) {
    const auto k = static_cast<std::size_t>(c);
    const JointIndex s = source_[k];
    const JointIndex p = canonical.parent(c);
    if (s != kNoJoint) {
      const auto sk = static_cast<std::size_t>(s);
      world[k] = (clip_world[sk] * clip_tpose_world_inverse_[sk] * canonical_tpose_world_[k]).normalized();
    } else {
      world[k] = p == kNoJoint ? canonical_tpose_local_[k]
                               : (world[static_cast<std::size_t>(p)] * canonical_tpose_local_[k]).normalized();
    }
    out.local_rotations[k] =
        p == kNoJoint ? world[k] : (world[static_cast<std::size_t>(p)].conjugate() * world[k]).normalized();
  }
  return out;
}

Skeleton mean_skeleton(const std::vector<Skeleton>& skeletons, const std::vector<std::string>& names) {
  if (skeletons.empty()) throw BakeError("no skeleton to average");
  Skeleton mean = skeletons.front();
  const auto n = static_cast<std::size_t>(mean.joint_count());
  std::vector<Vec3> offsets(n, Vec3::Zero()), ends(n, Vec3::Zero());
  for (std::size_t i = 0; i < skeletons.size(); ++i) {
    const Skeleton& s = skeletons[i];
    const std::string difference = hierarchy_difference(mean, s);
    if (!difference.empty()) {
      throw BakeError(names[i] + ": --skeleton mean averages skeletons of the first clip's hierarchy: " + difference);
    }
    const int folded = depth_of(s, s.find(mean.name(0)));
    for (std::size_t c = 0; c < n; ++c) {
      const auto j = static_cast<JointIndex>(static_cast<int>(c) + folded);
      offsets[c] += c == 0 ? skeletons.front().rest_offset(0) : s.rest_offset(j);
      ends[c] += s.end_site_offset(j);
    }
  }
  Skeleton out;
  const float inv = 1.0f / static_cast<float>(skeletons.size());
  for (std::size_t c = 0; c < n; ++c) {
    const auto j = static_cast<JointIndex>(c);
    if (out.add_joint(mean.name(j), mean.parent(j), offsets[c] * inv) != Result::ok)
      throw BakeError("cannot build the mean skeleton");
    if (mean.has_end_site(j) && out.set_end_site(j, ends[c] * inv) != Result::ok)
      throw BakeError("cannot build the mean skeleton");
  }
  return out;
}

}  // namespace sparsecap::bake
