#include "sparsecap/bake/bake.h"

#include "sparsecap/platform/text_file.h"

#include <fnmatch.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <iterator>
#include <sstream>

#include "sparsecap/bake/motion_ops.h"
#include "sparsecap/bake/retarget.h"
#include "sparsecap/core/forward_kinematics.h"
#include "sparsecap/core/sensor_features.h"
#include "sparsecap/tools/asf_amc.h"
#include "sparsecap/tools/bvh.h"
#include "sparsecap/tools/bvh_pose.h"

namespace sparsecap::bake {
namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point start) { return std::chrono::duration<double>(Clock::now() - start).count(); }

bool matches_any(const std::string& path, const std::vector<std::string>& globs) {
  return std::any_of(globs.begin(), globs.end(),
                     [&](const std::string& g) { return fnmatch(g.c_str(), path.c_str(), 0) == 0; });
}

struct PresetSensor {
  const char* name;
  std::vector<const char*> joints;  // alternatives, first found wins
};

struct Preset {
  const char* name;
  std::vector<PresetSensor> sensors;  // the first five are the default set
};

const std::vector<Preset>& presets() {
  static const std::vector<Preset> kPresets = {
      {"cmu-daz",
       {{"pelvis", {"hip"}},
        {"lhand", {"lHand"}},
        {"rhand", {"rHand"}},
        {"lankle", {"lFoot"}},
        {"rankle", {"rFoot"}},
        {"head", {"head"}}}},
      {"cmu-iclone",
       {{"pelvis", {"CC_Base_Hip"}},
        {"lhand", {"CC_Base_L_Hand"}},
        {"rhand", {"CC_Base_R_Hand"}},
        {"lankle", {"CC_Base_L_Foot"}},
        {"rankle", {"CC_Base_R_Foot"}},
        {"head", {"CC_Base_Head"}}}},
      {"cmu-hahne",
       // Hahne's two BVH skeletons, then CMU's ASF bone names (tools/asf_amc.h: a joint sits at
       // its bone's start, so lwrist is the wrist and lfoot the ankle).
       {{"pelvis", {"Hips", "root"}},
        {"lhand", {"LeftHand", "LeftWrist", "lwrist"}},
        {"rhand", {"RightHand", "RightWrist", "rwrist"}},
        {"lankle", {"LeftFoot", "LeftAnkle", "lfoot"}},
        {"rankle", {"RightFoot", "RightAnkle", "rfoot"}},
        {"head", {"Head", "head"}}}},
  };
  return kPresets;
}

JointIndex find_preset_joint(const Skeleton& skeleton, const PresetSensor& sensor) {
  for (const char* joint : sensor.joints) {
    const JointIndex j = skeleton.find(joint);
    if (j != kNoJoint) return j;
  }
  return kNoJoint;
}

const Preset* pick_preset(const Skeleton& skeleton, const std::string& name) {
  for (const Preset& p : presets()) {
    if (!name.empty()) {
      if (name == p.name) return &p;
      continue;
    }
    const bool all_found = std::all_of(p.sensors.begin(), p.sensors.begin() + 5, [&](const PresetSensor& s) {
      return find_preset_joint(skeleton, s) != kNoJoint;
    });
    if (all_found) return &p;
  }
  return nullptr;
}

// The pelvis joint's facing direction in its own frame, from a reference pose: the character's
// left (left hand minus right hand, horizontal) crossed with up. +Z when there are no hands.
Vec3 pelvis_forward_local(const Skeleton& skeleton, const SensorSet& set, const Pose& reference) {
  const int lhand = set.find("lhand"), rhand = set.find("rhand");
  std::vector<Transform> world(static_cast<std::size_t>(skeleton.joint_count()));
  ForwardKinematicsJob fk{&skeleton, &reference, world};
  if (fk.run() != Result::ok) return Vec3::UnitZ();
  const Quat pelvis = world[static_cast<std::size_t>(set.sensors[0].joint)].rotation;
  if (lhand < 0 || rhand < 0) return pelvis.conjugate() * Vec3::UnitZ();
  Vec3 left = world[static_cast<std::size_t>(set.sensors[static_cast<std::size_t>(lhand)].joint)].translation -
              world[static_cast<std::size_t>(set.sensors[static_cast<std::size_t>(rhand)].joint)].translation;
  left.y() = 0.0f;
  if (left.norm() < 1e-3f) return pelvis.conjugate() * Vec3::UnitZ();
  const Vec3 forward = left.normalized().cross(Vec3::UnitY());
  return (pelvis.conjugate() * forward).normalized();
}

std::string clip_label(const std::string& name, bool mirrored, double speed, int segment) {
  std::string label = name;
  if (segment > 0) label += " #" + std::to_string(segment + 1);
  if (mirrored) label += " mirrored";
  if (speed != 1.0) {
    std::ostringstream s;
    s << " x" << speed;
    label += s.str();
  }
  if (label.size() > 63) label = label.substr(label.size() - 63);
  return label;
}

void append_features(const Skeleton& skeleton, const SensorSet& set, double rate_hz, const std::vector<Pose>& poses,
                     std::vector<float>& raw_features) {
  const auto d = static_cast<std::size_t>(set.feature_dimension());
  const auto n_sensors = static_cast<std::size_t>(set.count);
  std::vector<Transform> world(static_cast<std::size_t>(skeleton.joint_count()));
  std::vector<std::array<SensorSample, kMaxSensors>> samples(poses.size());
  for (std::size_t i = 0; i < poses.size(); ++i) {
    ForwardKinematicsJob fk{&skeleton, &poses[i], world};
    if (fk.run() != Result::ok) throw BakeError("forward kinematics failed");
    for (std::size_t s = 0; s < n_sensors; ++s) {
      const Transform& t = world[static_cast<std::size_t>(set.sensors[s].joint)];
      samples[i][s] = {t.translation, t.rotation};
    }
  }
  const std::size_t base = raw_features.size();
  raw_features.resize(base + poses.size() * d);
  for (std::size_t i = 0; i < poses.size(); ++i) {
    // Backward differences; the history is clamped at the segment start (zero derivatives).
    const std::size_t i1 = i >= 1 ? i - 1 : 0, i2 = i >= 2 ? i - 2 : 0;
    SensorFeatureJob job{&set,
                         std::span<const SensorSample>(samples[i].data(), n_sensors),
                         std::span<const SensorSample>(samples[i1].data(), n_sensors),
                         std::span<const SensorSample>(samples[i2].data(), n_sensors),
                         static_cast<float>(1.0 / rate_hz),
                         std::span<float>(raw_features.data() + base + i * d, d)};
    if (job.run() != Result::ok) throw BakeError("feature computation failed");
  }
}

}  // namespace

std::vector<BakeSource> select_sources(const tools::ClipManifest& manifest, const std::vector<std::string>& includes,
                                       const std::vector<std::string>& excludes) {
  std::vector<BakeSource> out;
  for (const tools::ClipManifestEntry& e : manifest.clips) {
    if (!includes.empty() && !matches_any(e.path, includes)) continue;
    if (matches_any(e.path, excludes)) continue;
    out.push_back({e.path, e.file, e.true_fps, e.frame0_is_tpose, e.metres_per_unit(), {}});
  }
  if (out.empty()) throw BakeError("no clip of the manifest matches the --include/--exclude globs");
  return out;
}

std::vector<std::string> sensor_preset_names() {
  std::vector<std::string> names;
  for (const Preset& p : presets()) names.emplace_back(p.name);
  return names;
}

SensorSet make_sensor_set(const Skeleton& skeleton, const std::string& preset_name,
                          const std::vector<std::string>& sensors, const MetricWeights& weights) {
  const Preset* preset = pick_preset(skeleton, preset_name);
  if (!preset_name.empty() && preset == nullptr) {
    throw BakeError("unknown sensor preset '" + preset_name + "' (known: cmu-daz, cmu-iclone, cmu-hahne)");
  }
  std::vector<std::string> entries = sensors;
  if (entries.empty()) {
    if (preset == nullptr) {
      throw BakeError("no sensor preset fits this skeleton (root '" + std::string(skeleton.name(0)) +
                      "'): name the sensors with --sensors name=joint,...");
    }
    for (std::size_t i = 0; i < 5; ++i) entries.emplace_back(preset->sensors[i].name);
  }
  SensorSet set;
  set.weights = weights;
  for (const std::string& entry : entries) {
    const auto eq = entry.find('=');
    const std::string name = entry.substr(0, eq);
    JointIndex joint = kNoJoint;
    if (eq != std::string::npos) {
      const std::string joint_name = entry.substr(eq + 1);
      joint = skeleton.find(joint_name);
      if (joint == kNoJoint) throw BakeError("sensor '" + name + "': the skeleton has no joint '" + joint_name + "'");
    } else {
      if (preset == nullptr) throw BakeError("sensor '" + name + "' needs a joint (name=joint): no preset fits");
      const auto it = std::find_if(preset->sensors.begin(), preset->sensors.end(),
                                   [&](const PresetSensor& s) { return name == s.name; });
      if (it == preset->sensors.end()) {
        throw BakeError("preset " + std::string(preset->name) + " has no sensor '" + name +
                        "' (pelvis, lhand, rhand, lankle, rankle, head)");
      }
      joint = find_preset_joint(skeleton, *it);
      if (joint == kNoJoint) throw BakeError("the skeleton lacks the joint of preset sensor '" + name + "'");
    }
    if (set.add(name, joint) != Result::ok) {
      throw BakeError("sensor '" + name + "' cannot be added (duplicate, name too long, or more than " +
                      std::to_string(kMaxSensors) + " sensors)");
    }
  }
  if (set.count == 0) throw BakeError("the sensor set is empty");
  // The first sensor defines the heading frame. Without a pelvis sensor it is the reference the
  // reconstructor places the body from (the right hand alone, the paper's 1-sensor setup).
  if (set.find("pelvis") > 0) {
    throw BakeError("the first sensor must be 'pelvis' when the set has one (it defines the heading frame)");
  }
  if (set.feature_dimension() == 0) throw BakeError("every metric weight is zero");
  return set;
}

LimbJoints preset_limbs(const Skeleton& skeleton) {
  LimbJoints limbs;
  const Preset* preset = pick_preset(skeleton, "");
  if (preset == nullptr) return limbs;
  JointIndex* slots[] = {&limbs.pelvis, &limbs.lhand, &limbs.rhand, &limbs.lfoot, &limbs.rfoot, &limbs.head};
  for (std::size_t i = 0; i < 6 && i < preset->sensors.size(); ++i)
    *slots[i] = find_preset_joint(skeleton, preset->sensors[i]);
  return limbs;
}

namespace {

// A clip file read whole: its clip, skeleton and units (BakeError naming it when unreadable).
struct ReadClip {
  tools::BvhClip clip;
  Skeleton skeleton;
  std::vector<std::string> warnings;
  float metres_per_unit = 0.01f;  ///< the source's, or an ASF's own
};

// An AMC motion and its ASF skeleton (asf_file, else found by CMU's naming): read into the BVH
// clip form, in the ASF's units.
ReadClip read_amc_clip(const std::string& name, const std::filesystem::path& file,
                       const std::filesystem::path& asf_file, double fps, tools::SourceHasher* hasher) {
  std::filesystem::path asf = asf_file;
  if (asf.empty()) {
    const std::optional<std::filesystem::path> found = tools::find_asf_for_amc(file);
    if (!found) {
      throw BakeError(name +
                      ": no ASF skeleton for this AMC file (looked for SUBJECT.asf, then the folder's only .asf)");
    }
    asf = *found;
  }
  std::string asf_text, amc_text;
  if (const std::optional<tools::TextError> e = platform::read_text_file(asf, asf_text)) {
    throw BakeError(asf.string() + ": " + e->message);
  }
  if (const std::optional<tools::TextError> e = platform::read_text_file(file, amc_text)) {
    throw BakeError(file.string() + ": " + e->message);
  }
  if (hasher != nullptr) {
    hasher->add(asf.string(), std::as_bytes(std::span<const char>(asf_text.data(), asf_text.size())));
    hasher->add(name, std::as_bytes(std::span<const char>(amc_text.data(), amc_text.size())));
  }
  tools::AsfAmcReadOptions read_options;
  read_options.fps = fps;
  tools::AsfAmcReadResult read = tools::read_asf_amc(asf_text, amc_text, read_options);
  if (!read.ok()) throw BakeError(read.error->format(read.error_in_amc ? name : asf.string()));
  ReadClip out{std::move(read.clip), {}, {}, read.metres_per_unit};
  if (tools::bvh_to_skeleton(out.clip, out.metres_per_unit, out.skeleton) != Result::ok) {
    throw BakeError(name + ": its hierarchy cannot be a skeleton");
  }
  return out;
}

ReadClip read_clip(const std::string& name, const std::filesystem::path& file, double fps, float metres_per_unit,
                   tools::SourceHasher* hasher, const std::filesystem::path& asf_file = {}) {
  if (tools::is_amc_path(file)) return read_amc_clip(name, file, asf_file, fps, hasher);
  std::string text;
  if (const std::optional<tools::TextError> e = platform::read_text_file(file, text)) {
    throw BakeError(file.string() + ": " + e->message);
  }
  if (hasher != nullptr) hasher->add(name, std::as_bytes(std::span<const char>(text.data(), text.size())));
  tools::BvhReadOptions read_options;
  read_options.fps_override = fps;
  read_options.trust_frame_lines = true;  // a take cut by a crash reads by its complete lines
  tools::BvhReadResult read = tools::read_bvh(text, read_options);
  if (!read.ok()) throw BakeError(read.error->format(name));
  ReadClip out{std::move(read.clip), {}, std::move(read.warnings), metres_per_unit};
  if (tools::bvh_to_skeleton(out.clip, metres_per_unit, out.skeleton) != Result::ok) {
    throw BakeError(name + ": its hierarchy cannot be a skeleton");
  }
  return out;
}

// "FILE.bvh:FRAME" -> the frame's pose on the canonical skeleton.
Pose read_given_tpose(const std::string& spec, const Skeleton& canonical, const Pose& canonical_tpose,
                      const JointMap* canonical_map) {
  const auto colon = spec.rfind(':');
  int frame = -1;
  if (colon != std::string::npos) {
    try {
      std::size_t used = 0;
      frame = std::stoi(spec.substr(colon + 1), &used);
      if (used != spec.size() - colon - 1) frame = -1;
    } catch (const std::exception&) {
      frame = -1;
    }
  }
  if (frame < 0) throw BakeError("--tpose-from '" + spec + "': give FILE.bvh:FRAME (frame 0 is the first)");
  const std::string file = spec.substr(0, colon);
  const ReadClip read = read_clip(file, file, 0.0, tools::guess_metres_per_unit(file), nullptr);
  if (frame >= read.clip.frame_count) {
    throw BakeError("--tpose-from '" + spec + "': the file has " + std::to_string(read.clip.frame_count) + " frames");
  }
  Pose pose;
  if (tools::bvh_frame_to_pose(read.clip, frame, read.metres_per_unit, pose) != Result::ok) {
    throw BakeError("--tpose-from '" + spec + "': the frame cannot be converted to a pose");
  }
  if (read.skeleton.same_structure(canonical, 1e-4f)) return pose;
  const JointMap clip_map = canonical_map != nullptr ? JointMap::builtin_for(read.skeleton) : JointMap{};
  const Pose clip_rest = skeleton_tpose(read.skeleton, preset_limbs(read.skeleton));
  const Retargeter retarget(canonical, read.skeleton, canonical_map, canonical_map != nullptr ? &clip_map : nullptr,
                            &canonical_tpose, &clip_rest, preset_limbs(canonical).lfoot, file);
  return retarget.apply(pose);
}

}  // namespace

namespace {

// Keeps poses floor(i * n / count), i < count, of the n in contents (and their raw features, d
// numbers a pose); the clips are cut to the kept poses and the empty ones dropped.
void subsample_poses(std::size_t count, tools::BlobContents* contents, std::vector<float>* raw_features) {
  const std::size_t n = contents->root_translations.size();
  const auto d = static_cast<std::size_t>(contents->sensor_set.feature_dimension());
  const auto joints = static_cast<std::size_t>(contents->skeleton.joint_count());
  std::vector<Vec3> roots;
  std::vector<Quat> rotations;
  std::vector<float> features;
  std::vector<tools::BlobClip> clips;
  roots.reserve(count);
  rotations.reserve(count * joints);
  features.reserve(count * d);
  std::size_t kept = 0;
  for (const tools::BlobClip& clip : contents->clips) {
    tools::BlobClip cut = clip;
    cut.first_pose = static_cast<std::uint32_t>(roots.size());
    cut.pose_count = 0;
    const std::size_t end = std::size_t{clip.first_pose} + clip.pose_count;
    for (; kept < count; ++kept) {
      const std::size_t pose = kept * n / count;
      if (pose >= end) break;
      if (cut.pose_count == 0)
        cut.source_frame_offset = clip.source_frame_offset + static_cast<std::uint32_t>(pose - clip.first_pose);
      roots.push_back(contents->root_translations[pose]);
      rotations.insert(rotations.end(), contents->rotations.begin() + static_cast<std::ptrdiff_t>(pose * joints),
                       contents->rotations.begin() + static_cast<std::ptrdiff_t>((pose + 1) * joints));
      features.insert(features.end(), raw_features->begin() + static_cast<std::ptrdiff_t>(pose * d),
                      raw_features->begin() + static_cast<std::ptrdiff_t>((pose + 1) * d));
      ++cut.pose_count;
    }
    if (cut.pose_count > 0) clips.push_back(cut);
  }
  contents->root_translations = std::move(roots);
  contents->rotations = std::move(rotations);
  contents->clips = std::move(clips);
  *raw_features = std::move(features);
}

}  // namespace

tools::BlobBytes bake_database(const std::vector<BakeSource>& sources, const BakeOptions& options,
                               BakeReport* out_report) {
  if (sources.empty()) throw BakeError("nothing to bake: no source clips");
  if (!(options.rate_hz > 0.0) || options.speeds.empty())
    throw BakeError("the database rate and speeds must be positive");
  for (double s : options.speeds) {
    if (!(s > 0.0)) throw BakeError("playback speeds must be positive");
  }
  BakeReport report;
  tools::BlobContents contents;
  tools::SourceHasher hasher;
  std::vector<float> raw_features;
  std::vector<JointIndex> twins;
  std::optional<Pose> calibration;
  const float max_head_rad = degrees_to_radians(options.max_head_rotation_deg);
  double t_read = 0.0, t_features = 0.0;

  // The canonical skeleton (retarget.h) and how other hierarchies map onto it.
  std::optional<Skeleton> canonical;
  if (options.skeleton == "mean") {
    std::vector<Skeleton> skeletons;
    std::vector<std::string> names;
    for (const BakeSource& source : sources) {
      skeletons.push_back(without_root_chain(
          read_clip(source.name, source.file, source.fps, source.metres_per_unit, nullptr, source.asf_file).skeleton));
      names.push_back(source.name);
    }
    canonical = without_root_chain(mean_skeleton(skeletons, names));
    report.canonical_skeleton = "the mean of the " + std::to_string(skeletons.size()) + " clips' skeletons";
  } else if (!options.skeleton.empty()) {
    canonical = without_root_chain(
        read_clip(options.skeleton, options.skeleton, 0.0, tools::guess_metres_per_unit(options.skeleton), nullptr)
            .skeleton);
    report.canonical_skeleton = options.skeleton;
  }
  std::optional<JointMap> file_map;
  if (!options.joint_map.empty() && options.joint_map != "builtin") file_map = read_joint_map(options.joint_map);
  std::optional<JointMap> canonical_map;
  std::optional<Pose> canonical_tpose;  // for retargeting through a map
  LimbJoints limbs;

  for (std::size_t source_index = 0; source_index < sources.size(); ++source_index) {
    const BakeSource& source = sources[source_index];
    const auto t0 = Clock::now();
    const ReadClip read =
        read_clip(source.name, source.file, source.fps, source.metres_per_unit, &hasher, source.asf_file);
    for (const std::string& warning : read.warnings) report.warnings.push_back(source.name + ": " + warning);
    const tools::BvhClip& clip = read.clip;
    const Skeleton& skeleton = read.skeleton;

    if (source_index == 0) {
      if (!canonical) {
        canonical = without_root_chain(skeleton);
        report.canonical_skeleton = "the first clip's (" + source.name + ")";
      }
      contents.skeleton = *canonical;
      contents.sensor_set = make_sensor_set(contents.skeleton, options.preset, options.sensors, options.weights);
      limbs = preset_limbs(contents.skeleton);
      if (!options.joint_map.empty()) canonical_map = file_map ? *file_map : JointMap::builtin_for(contents.skeleton);
      if (options.mirror) {
        std::string why;
        twins = mirror_map(contents.skeleton, &why);
        if (twins.empty()) throw BakeError(source.name + ": cannot mirror: " + why);
      }
    }
    std::optional<Retargeter> retarget;
    BakeClipReport clip_report{source.name, clip.frame_count, 0, 0};
    if (!skeleton.same_structure(contents.skeleton, 1e-4f)) {
      std::optional<JointMap> clip_map;
      std::optional<Pose> clip_tpose;
      if (canonical_map && !hierarchy_difference(contents.skeleton, skeleton).empty()) {
        clip_map = file_map ? *file_map : JointMap::builtin_for(skeleton);
        if (!canonical_tpose) canonical_tpose = calibration ? *calibration : skeleton_tpose(contents.skeleton, limbs);
        Pose frame0;
        if (source.frame0_is_tpose && tools::bvh_frame_to_pose(clip, 0, read.metres_per_unit, frame0) == Result::ok) {
          clip_tpose = frame0;
        } else {
          clip_tpose = skeleton_tpose(skeleton, preset_limbs(skeleton));
        }
      }
      retarget.emplace(contents.skeleton, skeleton, canonical_map ? &*canonical_map : nullptr,
                       clip_map ? &*clip_map : nullptr, canonical_tpose ? &*canonical_tpose : nullptr,
                       clip_tpose ? &*clip_tpose : nullptr, limbs.lfoot, source.name);
      clip_report.retargeted = true;
      clip_report.through_map = retarget->through_map();
      clip_report.folded_root_joints = retarget->folded_root_joints();
      clip_report.scale = retarget->scale();
      clip_report.bone_spread = retarget->bone_spread();
      clip_report.bone_spread_scaled = retarget->bone_spread_scaled();
    }

    const int first_frame = source.frame0_is_tpose ? 1 + options.blend_in_frames : 0;
    std::vector<Pose> all(static_cast<std::size_t>(std::max(0, clip.frame_count)));
    for (int f = 0; f < clip.frame_count; ++f) {
      if (tools::bvh_frame_to_pose(clip, f, read.metres_per_unit, all[static_cast<std::size_t>(f)]) != Result::ok) {
        throw BakeError(source.name + ": frame " + std::to_string(f) + " cannot be converted to a pose");
      }
      if (retarget) all[static_cast<std::size_t>(f)] = retarget->apply(all[static_cast<std::size_t>(f)]);
    }
    if (source.frame0_is_tpose && !all.empty()) {
      // The first T-pose is the reference; others that differ by more than a degree at some
      // joint (subjects hold slightly different ones) are kept too, for the calibration to
      // pick the one that fits the performer best.
      const auto differs = [&](const Pose& kept) {
        for (int j = 1; j < all[0].joint_count; ++j) {
          const auto k = static_cast<std::size_t>(j);
          if (rotation_angle_between(kept.local_rotations[k], all[0].local_rotations[k]) > degrees_to_radians(1.0f))
            return true;
        }
        return false;
      };
      if (!calibration) {
        calibration = all[0];
      } else if (differs(*calibration) &&
                 std::all_of(contents.more_calibration_poses.begin(), contents.more_calibration_poses.end(), differs) &&
                 contents.more_calibration_poses.size() < blob::kMaxExtraCalibrationPoses) {
        contents.more_calibration_poses.push_back(all[0]);
      }
    }

    // Split the searchable frames into runs free of corrupt (head-flipped) frames.
    const JointIndex head = find_head_joint(contents.skeleton);
    std::vector<std::pair<int, int>> runs;  // [begin, end) file frames
    for (int f = first_frame; f < clip.frame_count;) {
      if (head_is_flipped(all[static_cast<std::size_t>(f)], head, max_head_rad)) {
        ++clip_report.dropped_head_frames;
        ++f;
        continue;
      }
      int end = f;
      while (end < clip.frame_count && !head_is_flipped(all[static_cast<std::size_t>(end)], head, max_head_rad)) ++end;
      runs.emplace_back(f, end);
      f = end;
    }
    const double source_rate = 1.0 / clip.frame_time_s;
    for (std::size_t r = 0; r < runs.size(); ++r) {
      const std::vector<Pose> run(all.begin() + runs[r].first, all.begin() + runs[r].second);
      if (run.size() < 3) continue;  // too short for derivatives
      for (int mirrored = 0; mirrored <= (options.mirror ? 1 : 0); ++mirrored) {
        for (double speed : options.speeds) {
          std::vector<Pose> poses = resample(run, source_rate, options.rate_hz, speed);
          if (mirrored) {
            for (Pose& p : poses) p = mirror(p, twins);
          }
          tools::BlobClip entry;
          entry.name = clip_label(source.name, mirrored != 0, speed, static_cast<int>(r));
          entry.first_pose = static_cast<std::uint32_t>(contents.root_translations.size());
          entry.pose_count = static_cast<std::uint32_t>(poses.size());
          entry.rate_hz = static_cast<float>(options.rate_hz);
          entry.source_frame_offset = static_cast<std::uint32_t>(runs[r].first);
          entry.flags = mirrored ? 1u : 0u;
          contents.clips.push_back(entry);
          for (const Pose& p : poses) {
            contents.root_translations.push_back(p.local_translations[0]);
            for (int j = 0; j < p.joint_count; ++j) {
              contents.rotations.push_back(p.local_rotations[static_cast<std::size_t>(j)].normalized());
            }
          }
          clip_report.poses += poses.size();
        }
      }
    }
    t_read += seconds_since(t0);
    report.dropped_head_frames += clip_report.dropped_head_frames;
    report.clips.push_back(clip_report);
    if (options.progress) options.progress(source_index + 1, sources.size(), contents.root_translations.size());
  }

  if (contents.root_translations.empty())
    throw BakeError("nothing left to bake: every clip is shorter than 3 frames after trimming");
  // The calibration T-pose when the clips hold none, or the one given (docs/retargeting.md).
  if (!options.tpose_from.empty()) {
    if (!canonical_tpose) canonical_tpose = calibration ? *calibration : skeleton_tpose(contents.skeleton, limbs);
    const JointMap builtin = JointMap::builtin_for(contents.skeleton);
    calibration = read_given_tpose(options.tpose_from, contents.skeleton, *canonical_tpose,
                                   canonical_map ? &*canonical_map : &builtin);
    report.calibration_source = TPoseSource::kGivenFrame;
  } else if (!calibration && limbs.complete(contents.skeleton)) {
    calibration = skeleton_tpose(contents.skeleton, limbs, &report.calibration_source);
  }
  contents.calibration_pose_source = static_cast<std::uint32_t>(report.calibration_source);
  const auto d = static_cast<std::size_t>(contents.sensor_set.feature_dimension());

  // Direction the pelvis faces in its own frame, from the calibration T-pose (or the first pose).
  Pose reference = calibration ? *calibration : Pose::rest(contents.skeleton);
  contents.sensor_set.pelvis_forward_local = pelvis_forward_local(contents.skeleton, contents.sensor_set, reference);
  {
    // Features need the heading, hence the forward axis: computed once every pose is in.
    const auto t2 = Clock::now();
    std::vector<Pose> clip_poses;
    for (const tools::BlobClip& c : contents.clips) {
      clip_poses.resize(c.pose_count);
      for (std::uint32_t i = 0; i < c.pose_count; ++i) {
        Pose& p = clip_poses[i];
        p = Pose::rest(contents.skeleton);
        const std::size_t pose = c.first_pose + i;
        p.local_translations[0] = contents.root_translations[pose];
        for (int j = 0; j < p.joint_count; ++j) {
          p.local_rotations[static_cast<std::size_t>(j)] =
              contents.rotations[pose * static_cast<std::size_t>(p.joint_count) + static_cast<std::size_t>(j)];
        }
      }
      append_features(contents.skeleton, contents.sensor_set, options.rate_hz, clip_poses, raw_features);
    }
    t_features += seconds_since(t2);
  }

  if (options.max_poses > 0 && options.max_poses < contents.root_translations.size()) {
    subsample_poses(options.max_poses, &contents, &raw_features);
  }
  const std::size_t n = contents.root_translations.size();

  // Standardise: per-dimension mean; per-term scale sqrt(c_term / total variance of the term),
  // so each term's expected squared distance is its weight.
  const tools::FeatureMoments moments = tools::feature_moments(raw_features, d);
  const std::vector<double>& var = moments.variance;
  contents.normalisation_mean.assign(moments.mean.begin(), moments.mean.end());
  contents.normalisation_scale.assign(d, 1.0f);
  std::size_t k0 = 0;
  for (int t = 0; t < kFeatureTermCount; ++t) {
    const auto term = static_cast<FeatureTerm>(t);
    const float c = contents.sensor_set.weights[term];
    if (!(c > 0.0f)) continue;
    const std::size_t width = static_cast<std::size_t>(feature_term_width(term) * contents.sensor_set.count);
    double total = 0.0;
    for (std::size_t k = k0; k < k0 + width; ++k) total += var[k];
    const double scale = total > 1e-18 ? std::sqrt(c / total) : std::sqrt(static_cast<double>(c));
    for (std::size_t k = k0; k < k0 + width; ++k) contents.normalisation_scale[k] = static_cast<float>(scale);
    k0 += width;
  }
  contents.standardise_features(raw_features);
  contents.calibration_pose = calibration;
  contents.source_hash = hasher.digest();
  // RTGT (format 1.3): every source's scale and spread, written only when some source was
  // retargeted, so bakes of one skeleton keep their bytes.
  if (std::any_of(report.clips.begin(), report.clips.end(), [](const BakeClipReport& c) { return c.retargeted; })) {
    for (const BakeClipReport& c : report.clips) {
      const std::size_t keep = std::min<std::size_t>(c.name.size(), blob::kMaxClipNameLength);
      contents.retargeting.push_back({c.name.substr(c.name.size() - keep), c.retargeted, c.through_map,
                                      c.folded_root_joints, c.scale, c.bone_spread, c.bone_spread_scaled});
    }
  }

  report.poses = n;
  report.feature_dimension = static_cast<int>(d);
  report.have_calibration_pose = calibration.has_value();
  report.calibration_poses = calibration ? 1 + static_cast<int>(contents.more_calibration_poses.size()) : 0;
  report.seconds_read = t_read;
  report.seconds_features = t_features;
  if (options.fit_global_model) {
    const auto t_model = Clock::now();
    contents.global_model = fit_global_model(contents, options.global_model);
    report.global_model = contents.global_model->record;
    report.seconds_global_model = seconds_since(t_model);
  }
  tools::BlobBytes bytes = tools::build_blob(contents, options.build, &report.build);
  if (out_report != nullptr) *out_report = std::move(report);
  return bytes;
}

}  // namespace sparsecap::bake
