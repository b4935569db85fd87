// The shared CMU motion capture, read in place: clips.tsv against the files on disk, every
// clip parsed once and checked against its row, the cmu-daz T-pose the README describes,
// bit-exact write/read round trips of real clips, and the manifest's read options.
#include <doctest/doctest.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <set>
#include <string>
#include <vector>

#include "bvh_test_helpers.h"
#include "sparsecap/core/forward_kinematics.h"
#include "sparsecap/tools/asf_amc.h"
#include "sparsecap/tools/bvh.h"
#include "sparsecap/tools/bvh_pose.h"
#include "sparsecap/tools/clip_manifest.h"
#include "test_support.h"

using namespace sparsecap;
using namespace sparsecap::tools;
using sparsecap::test::check_same_clip;
using sparsecap::test::error_text;
using sparsecap::test::mocap_dir;

namespace {

ClipManifest load_manifest() {
  const ClipManifestResult read = read_clip_manifest(mocap_dir() / "clips.tsv");
  REQUIRE_MESSAGE(read.ok(), error_text(read.error, (mocap_dir() / "clips.tsv").string()));
  return read.manifest;
}

const ClipManifestEntry& entry(const ClipManifest& manifest, std::string_view path) {
  const ClipManifestEntry* found = manifest.find(path);
  REQUIRE_MESSAGE(found != nullptr, path << " is not in clips.tsv");
  return *found;
}

BvhClip read_clip(const std::filesystem::path& file, const BvhReadOptions& options = {}) {
  const BvhReadResult read = read_bvh_file(file, options);
  REQUIRE_MESSAGE(read.ok(), error_text(read.error, file.string()));
  return read.clip;
}

/// World transforms of one frame.
std::vector<Transform> frame_world(const BvhClip& clip, const Skeleton& skeleton, int frame, float metres_per_unit) {
  Pose pose;
  REQUIRE(bvh_frame_to_pose(clip, frame, metres_per_unit, pose) == Result::ok);
  std::vector<Transform> world(static_cast<std::size_t>(skeleton.joint_count()));
  const ForwardKinematicsJob fk{&skeleton, &pose, world};
  REQUIRE(fk.run() == Result::ok);
  return world;
}

Vec3 joint_position(const Skeleton& skeleton, const std::vector<Transform>& world, std::string_view name) {
  const JointIndex j = skeleton.find(name);
  REQUIRE_MESSAGE(j != kNoJoint, "no joint " << name);
  return world[static_cast<std::size_t>(j)].translation;
}

/// Angle in degrees between a segment and the horizontal (XZ) plane.
float degrees_from_horizontal(const Vec3& from, const Vec3& to) {
  const Vec3 d = to - from;
  return radians_to_degrees(std::asin(std::abs(d.y()) / d.norm()));
}

}  // namespace

TEST_CASE("clips.tsv lists every .bvh file under mocap/, and every listed file exists") {
  const ClipManifest manifest = load_manifest();
  CHECK(manifest.clips.size() == 106);
  std::set<std::string> on_disk;
  for (const auto& item : std::filesystem::recursive_directory_iterator(mocap_dir())) {
    if (item.is_regular_file() && item.path().extension() == ".bvh") {
      on_disk.insert(item.path().lexically_relative(mocap_dir()).generic_string());
    }
  }
  for (const std::string& path : on_disk) {
    CAPTURE(path);
    CHECK(manifest.find(path) != nullptr);
  }
  for (const ClipManifestEntry& clip : manifest.clips) {
    CAPTURE(clip.path);
    CHECK(on_disk.count(clip.path) == 1);
  }
}

TEST_CASE("every clip in clips.tsv parses and matches its row (frames, joints, root, rate)") {
  // Each file is parsed exactly once here; the suite must stay fast under ASan and QEMU.
  const ClipManifest manifest = load_manifest();
  const auto start = std::chrono::steady_clock::now();
  std::uintmax_t bytes = 0;
  for (const ClipManifestEntry& row : manifest.clips) {
    CAPTURE(row.path);
    const BvhReadResult read = read_bvh_file(row.file);
    REQUIRE_MESSAGE(read.ok(), error_text(read.error, row.file.string()));
    const BvhClip& clip = read.clip;
    CHECK(read.warnings.empty());
    CHECK(clip.frame_count == row.frames);
    // The joints column counts ROOT and JOINT entries; End Sites are not joints.
    CHECK(clip.joints.size() == static_cast<std::size_t>(row.joints));
    CHECK(clip.joints[0].name == row.root);
    CHECK(1.0 / clip.frame_time_s == doctest::Approx(row.header_fps).epsilon(0.001));
    Skeleton skeleton;
    CHECK(bvh_to_skeleton(clip, row.metres_per_unit(), skeleton) == Result::ok);
    bytes += std::filesystem::file_size(row.file);
  }
  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  MESSAGE("parsed " << manifest.clips.size() << " clips, " << bytes / 1'000'000 << " MB in " << seconds << " s");
}

TEST_CASE("cmu-daz frame 0 is the T-pose of the README: arms near horizontal, wrists 1.244 m apart") {
  const ClipManifest manifest = load_manifest();
  const ClipManifestEntry& row = entry(manifest, "cmu-daz/135/martial_04.bvh");
  REQUIRE(row.frame0_is_tpose);
  const BvhClip clip = read_clip(row.file);
  Skeleton skeleton;
  REQUIRE(bvh_to_skeleton(clip, row.metres_per_unit(), skeleton) == Result::ok);
  const std::vector<Transform> world = frame_world(clip, skeleton, 0, row.metres_per_unit());
  const float left_arm =
      degrees_from_horizontal(joint_position(skeleton, world, "lShldr"), joint_position(skeleton, world, "lForeArm"));
  const float right_arm =
      degrees_from_horizontal(joint_position(skeleton, world, "rShldr"), joint_position(skeleton, world, "rForeArm"));
  CAPTURE(left_arm);
  CAPTURE(right_arm);
  CHECK(left_arm < 8.0f);
  CHECK(right_arm < 8.0f);
  const float wrists = (joint_position(skeleton, world, "lHand") - joint_position(skeleton, world, "rHand")).norm();
  CHECK(wrists == doctest::Approx(1.244).epsilon(0.01 / 1.244));
}

TEST_CASE("read -> write -> read is bit-exact on real clips of every family") {
  const ClipManifest manifest = load_manifest();
  const std::filesystem::path folder =
      std::filesystem::temp_directory_path() / ("sparsecap_test_shared_mocap_" + std::to_string(::getpid()));
  std::filesystem::create_directories(folder);
  for (const char* path : {"cmu-daz/088/88_05.bvh", "cmu-iclone/002/002_03.bvh", "cmu-hahne/131/131_01.bvh"}) {
    CAPTURE(path);
    const BvhClip original = read_clip(entry(manifest, path).file);
    const std::filesystem::path written = folder / std::filesystem::path(path).filename();
    const std::optional<TextError> error = write_bvh_file(written, original);
    REQUIRE_MESSAGE(!error, error_text(error, written.string()));
    check_same_clip(read_clip(written), original);
  }
  std::filesystem::remove_all(folder);
}

TEST_CASE("the manifest's read options: true frame rate and the T-pose dropped") {
  const ClipManifest manifest = load_manifest();
  const ClipManifestEntry& salsa = entry(manifest, "cmu-daz/salsa-060-061/salsa_01.bvh");
  CHECK(salsa.header_fps == 120.0);
  CHECK(salsa.true_fps == 60.0);
  const BvhClip file = read_clip(salsa.file);
  const BvhClip clip = read_clip(salsa.file, salsa.read_options());
  CHECK(clip.frame_time_s == doctest::Approx(1.0 / 60.0));
  CHECK(clip.frame_count == salsa.frames - 1);
  CHECK(clip.first_file_frame == 1);
  CHECK(test::bitwise_equal(clip.frame(0), file.frame(1)));
  CHECK(test::bitwise_equal(clip.frame(clip.frame_count - 1), file.frame(file.frame_count - 1)));

  const ClipManifestEntry& no_tpose = entry(manifest, "cmu-daz/014/14_37.bvh");
  CHECK_FALSE(no_tpose.frame0_is_tpose);
  const BvhClip whole = read_clip(no_tpose.file, no_tpose.read_options());
  CHECK(whole.frame_count == no_tpose.frames);
  CHECK(whole.first_file_frame == 0);

  const ClipManifestEntry& hahne = entry(manifest, "cmu-hahne/001/01_01.bvh");
  CHECK(hahne.metres_per_unit() == kMetresPerCmuUnit);
  CHECK(entry(manifest, "cmu-iclone/001/001_01.bvh").metres_per_unit() == kMetresPerCentimetre);
}

TEST_CASE("CMU's ASF/AMC original of 01_01 and Hahne's BVH conversion of it agree joint for joint") {
  const std::filesystem::path dir = mocap_dir() / "cmu-hahne";
  const AsfAmcReadResult amc = read_asf_amc_files(dir / "asf-amc/01.asf", dir / "asf-amc/01_01.amc");
  REQUIRE_MESSAGE(amc.ok(), error_text(amc.error, amc.error_in_amc ? "01_01.amc" : "01.asf"));
  const BvhClip bvh = read_clip(dir / "001/01_01.bvh");
  // CMU's units: 0.0254 / 0.45 m, the README's 0.0564 rounded.
  CHECK(amc.metres_per_unit == doctest::Approx(0.0254 / 0.45).epsilon(1e-6));
  CHECK(amc.metres_per_unit == doctest::Approx(kMetresPerCmuUnit).epsilon(1e-3));
  // The conversion's known differences: the BVH has a T-pose frame 0 added (BVH frame k + 1 is
  // AMC frame k), its own joint names, its numbers rounded (offsets to 5 decimals), and it drops
  // the length of every bone with several children (thorax, lwrist, rwrist): their children sit
  // at the bone's start (OFFSET 0 0 0), the neck and shoulders 2.06 units (11.6 cm) lower than
  // the ASF puts them, fingers and thumbs 1.7 units (9.8 cm) nearer the elbow. The comparison
  // moves them there too.
  REQUIRE(bvh.frame_count == amc.clip.frame_count + 1);
  CHECK(amc.clip.frame_time_s == doctest::Approx(bvh.frame_time_s).epsilon(1e-3));
  const std::vector<std::pair<const char*, const char*>> names = {{"root", "Hips"},
                                                                  {"lhipjoint", "LHipJoint"},
                                                                  {"lfemur", "LeftUpLeg"},
                                                                  {"ltibia", "LeftLeg"},
                                                                  {"lfoot", "LeftFoot"},
                                                                  {"ltoes", "LeftToeBase"},
                                                                  {"rhipjoint", "RHipJoint"},
                                                                  {"rfemur", "RightUpLeg"},
                                                                  {"rtibia", "RightLeg"},
                                                                  {"rfoot", "RightFoot"},
                                                                  {"rtoes", "RightToeBase"},
                                                                  {"lowerback", "LowerBack"},
                                                                  {"upperback", "Spine"},
                                                                  {"thorax", "Spine1"},
                                                                  {"lowerneck", "Neck"},
                                                                  {"upperneck", "Neck1"},
                                                                  {"head", "Head"},
                                                                  {"lclavicle", "LeftShoulder"},
                                                                  {"lhumerus", "LeftArm"},
                                                                  {"lradius", "LeftForeArm"},
                                                                  {"lwrist", "LeftHand"},
                                                                  {"lhand", "LeftFingerBase"},
                                                                  {"lfingers", "LFingers"},
                                                                  {"lthumb", "LThumb"},
                                                                  {"rclavicle", "RightShoulder"},
                                                                  {"rhumerus", "RightArm"},
                                                                  {"rradius", "RightForeArm"},
                                                                  {"rwrist", "RightHand"},
                                                                  {"rhand", "RightFingerBase"},
                                                                  {"rfingers", "RFingers"},
                                                                  {"rthumb", "RThumb"}};
  REQUIRE(amc.clip.joints.size() == names.size());
  REQUIRE(bvh.joints.size() == names.size());
  BvhClip as_hahne = amc.clip;
  std::vector<int> children(as_hahne.joints.size(), 0);
  for (const BvhJoint& j : as_hahne.joints) {
    if (j.parent >= 0) ++children[static_cast<std::size_t>(j.parent)];
  }
  std::set<std::string> moved;
  for (BvhJoint& j : as_hahne.joints) {
    if (j.parent > 0 && children[static_cast<std::size_t>(j.parent)] > 1) {
      moved.insert(as_hahne.joints[static_cast<std::size_t>(j.parent)].name);
      j.offset = Vec3::Zero();
    }
  }
  CHECK(moved == std::set<std::string>{"thorax", "lwrist", "rwrist"});
  // Both in the BVH's metres per unit, so that only the conversions are compared.
  Skeleton amc_skeleton, bvh_skeleton;
  REQUIRE(bvh_to_skeleton(as_hahne, kMetresPerCmuUnit, amc_skeleton) == Result::ok);
  REQUIRE(bvh_to_skeleton(bvh, kMetresPerCmuUnit, bvh_skeleton) == Result::ok);
  float worst_m = 0.0f, worst_end_m = 0.0f;
  std::string worst_joint;
  int worst_frame = 0;
  for (int f = 0; f < amc.clip.frame_count; ++f) {
    const std::vector<Transform> a = frame_world(as_hahne, amc_skeleton, f, kMetresPerCmuUnit);
    const std::vector<Transform> b = frame_world(bvh, bvh_skeleton, f + 1, kMetresPerCmuUnit);
    for (const auto& [asf_name, bvh_name] : names) {
      const float d = (joint_position(amc_skeleton, a, asf_name) - joint_position(bvh_skeleton, b, bvh_name)).norm();
      if (d > worst_m) {
        worst_m = d;
        worst_joint = asf_name;
        worst_frame = f;
      }
    }
    // The fingertips: End Sites, where rotation differences show most.
    for (const auto& [asf_name, bvh_name] : {std::pair{"lfingers", "LFingers"}, std::pair{"rthumb", "RThumb"}}) {
      const JointIndex ja = amc_skeleton.find(asf_name), jb = bvh_skeleton.find(bvh_name);
      const Vec3 ea = a[static_cast<std::size_t>(ja)].translation +
                      a[static_cast<std::size_t>(ja)].rotation * amc_skeleton.end_site_offset(ja);
      const Vec3 eb = b[static_cast<std::size_t>(jb)].translation +
                      b[static_cast<std::size_t>(jb)].rotation * bvh_skeleton.end_site_offset(jb);
      worst_end_m = std::max(worst_end_m, (ea - eb).norm());
    }
  }
  MESSAGE("ASF/AMC against the BVH conversion, " << amc.clip.frame_count << " frames x 31 joints: worst "
                                                 << worst_m * 1000.0f << " mm (" << worst_joint << ", frame "
                                                 << worst_frame << "), fingertips " << worst_end_m * 1000.0f << " mm");
  // Measured: 0.0054 mm (float rounding of the two conversions); the tolerance is 0.1 mm.
  CHECK(worst_m < 1e-4f);
  CHECK(worst_end_m < 1e-4f);
  // The other shared pair reads too: subject 11's own bone lengths, the same 31 joints.
  const AsfAmcReadResult other = read_asf_amc_files(dir / "asf-amc/11.asf", dir / "asf-amc/11_01.amc");
  REQUIRE_MESSAGE(other.ok(), error_text(other.error, other.error_in_amc ? "11_01.amc" : "11.asf"));
  CHECK(other.clip.joints.size() == names.size());
  CHECK(other.clip.frame_count > 500);
  for (std::size_t j = 0; j < names.size(); ++j) CHECK(other.clip.joints[j].name == amc.clip.joints[j].name);
}
