// Retargeting at bake time and the calibration T-pose of clips without one (tools/bake/
// retarget.h, calibration_tpose.h) on the shared clips: a scaled body keeps its rotations and
// foot contacts, other hierarchies are refused naming the joint, the cmu-iclone family bakes
// into one database with a synthesised T-pose, families mix through the joint map.
#include <doctest/doctest.h>

#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "bvh_test_helpers.h"
#include "sparsecap/bake/bake.h"
#include "sparsecap/bake/calibration_tpose.h"
#include "sparsecap/bake/retarget.h"
#include "sparsecap/core/blob.h"
#include "sparsecap/core/forward_kinematics.h"
#include "sparsecap/tools/blob_retargeting.h"
#include "sparsecap/tools/bvh.h"
#include "sparsecap/tools/bvh_pose.h"
#include "sparsecap/tools/clip_manifest.h"
#include "test_support.h"

using namespace sparsecap;

namespace {

std::vector<bake::BakeSource> sources(const std::vector<std::string>& includes) {
  const tools::ClipManifestResult m = tools::read_clip_manifest(test::mocap_dir() / "clips.tsv");
  REQUIRE(m.ok());
  return bake::select_sources(m.manifest, includes, {});
}

tools::BvhClip read_clip(const std::filesystem::path& file) {
  const tools::BvhReadResult r = tools::read_bvh_file(file, {});
  REQUIRE(r.ok());
  return r.clip;
}

Skeleton skeleton_of(const tools::BvhClip& clip) {
  Skeleton s;
  REQUIRE(tools::bvh_to_skeleton(clip, 0.01f, s) == Result::ok);
  return s;
}

std::vector<Vec3> world_positions(const Skeleton& skeleton, const Pose& pose) {
  std::vector<Transform> world(static_cast<std::size_t>(skeleton.joint_count()));
  ForwardKinematicsJob fk{&skeleton, &pose, world};
  REQUIRE(fk.run() == Result::ok);
  std::vector<Vec3> out;
  for (const Transform& t : world) out.push_back(t.translation);
  return out;
}

// A view of bytes, which must outlive it (not a temporary).
BlobView verify(const tools::BlobBytes& bytes) {
  BlobView view;
  REQUIRE(verify_blob(bytes, BlobVerifyLevel::kFull, &view) == Result::ok);
  return view;
}
BlobView verify(tools::BlobBytes&&) = delete;

// The clip with every OFFSET, End Site and position channel times factor: the same motion
// played by a body `factor` times as large.
tools::BvhClip scaled_clip(tools::BvhClip clip, float factor) {
  std::vector<bool> is_position(static_cast<std::size_t>(clip.channel_count()), false);
  std::size_t column = 0;
  for (tools::BvhJoint& joint : clip.joints) {
    joint.offset *= factor;
    joint.end_site_offset *= factor;
    for (const tools::BvhChannel c : joint.channels) {
      is_position[column++] = c == tools::BvhChannel::kXposition || c == tools::BvhChannel::kYposition ||
                              c == tools::BvhChannel::kZposition;
    }
  }
  for (std::size_t i = 0; i < clip.motion.size(); ++i) {
    if (is_position[i % is_position.size()]) clip.motion[i] *= factor;
  }
  return clip;
}

}  // namespace

TEST_CASE("a clip scaled by 1.1 and retargeted keeps its joint rotations exactly and its foot contacts within 1 mm") {
  const tools::BvhClip original = read_clip(test::mocap_dir() / "cmu-iclone/001/001_01.bvh");
  const tools::BvhClip scaled = scaled_clip(original, 1.1f);
  const Skeleton canonical = skeleton_of(original), big = skeleton_of(scaled);
  const bake::LimbJoints limbs = bake::preset_limbs(canonical);
  REQUIRE(limbs.complete(canonical));
  CHECK(bake::hierarchy_difference(canonical, big).empty());
  const bake::Retargeter retarget(canonical, big, nullptr, nullptr, nullptr, nullptr, limbs.lfoot, "scaled");
  CHECK(retarget.scale() == doctest::Approx(1.0 / 1.1).epsilon(1e-5));
  CHECK(retarget.bone_spread() == doctest::Approx(0.1).epsilon(1e-3));
  CHECK(retarget.bone_spread_scaled() < 1e-4f);
  float worst_foot_m = 0.0f;
  for (int f = 0; f < original.frame_count; f += 7) {
    Pose a, b;
    REQUIRE(tools::bvh_frame_to_pose(original, f, 0.01f, a) == Result::ok);
    REQUIRE(tools::bvh_frame_to_pose(scaled, f, 0.01f, b) == Result::ok);
    const Pose r = retarget.apply(b);
    for (int j = 0; j < canonical.joint_count(); ++j) {
      const auto k = static_cast<std::size_t>(j);
      CHECK(test::bitwise_equal(std::span<const float>(r.local_rotations[k].coeffs().data(), 4),
                                std::span<const float>(b.local_rotations[k].coeffs().data(), 4)));
    }
    const std::vector<Vec3> pa = world_positions(canonical, a), pr = world_positions(canonical, r);
    for (JointIndex foot : {limbs.lfoot, limbs.rfoot}) {
      worst_foot_m =
          std::max(worst_foot_m, (pa[static_cast<std::size_t>(foot)] - pr[static_cast<std::size_t>(foot)]).norm());
    }
  }
  CHECK(worst_foot_m < 1e-3f);

  // Through the bake: the scaled copy joins the original's database with its scale reported.
  const std::filesystem::path file = std::filesystem::temp_directory_path() / "sparsecap_retarget_scaled.bvh";
  REQUIRE(!tools::write_bvh_file(file, scaled));
  std::vector<bake::BakeSource> src = sources({"cmu-iclone/001/001_01.bvh"});
  src.push_back({"scaled", file, 60.0, false, 0.01f, {}});
  bake::BakeReport report;
  bake::BakeOptions options;
  options.fit_global_model = false;
  const tools::BlobBytes bytes = bake::bake_database(src, options, &report);
  std::filesystem::remove(file);
  REQUIRE(report.clips.size() == 2);
  CHECK_FALSE(report.clips[0].retargeted);
  CHECK(report.clips[1].retargeted);
  CHECK(report.clips[1].scale == doctest::Approx(1.0 / 1.1).epsilon(1e-5));
  // The blob keeps both sources' scales and spreads (RTGT, format 1.3), and inspect prints them.
  const BlobView view = verify(bytes);
  CHECK(view.header().format_minor == blob::kMinorWithRetargeting);
  REQUIRE(view.retargeting().size() == 2);
  const blob::RetargetRecord& original_record = view.retargeting()[0];
  const blob::RetargetRecord& scaled_record = view.retargeting()[1];
  CHECK(std::string(original_record.name.data()) == "cmu-iclone/001/001_01.bvh");
  CHECK(original_record.flags == 0);
  CHECK(original_record.scale == 1.0f);
  CHECK(std::string(scaled_record.name.data()) == "scaled");
  CHECK(scaled_record.flags == blob::kRetargetFlagRetargeted);
  CHECK(scaled_record.scale == report.clips[1].scale);
  CHECK(scaled_record.bone_spread == report.clips[1].bone_spread);
  CHECK(scaled_record.bone_spread_scaled == report.clips[1].bone_spread_scaled);
  const std::string text = tools::describe_retargeting(view, 0);
  INFO(text);
  CHECK(text.find("retargeting: 1 of 2 source clips onto the database skeleton (0 through the joint map), scales "
                  "0.9091..1.0000, bone-length spread up to 10.0 % (0.0 % after scaling)") != std::string::npos);
  CHECK(text.find("scaled                                          0.9091       10.0        0.0  same hierarchy") !=
        std::string::npos);
  CHECK(text.find("cmu-iclone/001/001_01.bvh") != std::string::npos);
}

TEST_CASE("a clip of another hierarchy without a joint map is refused naming the first joint that differs") {
  std::vector<bake::BakeSource> src = sources({"cmu-iclone/001/001_01.bvh"});
  src.push_back(sources({"cmu-daz/088/88_01.bvh"})[0]);
  bake::BakeOptions options;
  options.fit_global_model = false;
  try {
    (void)bake::bake_database(src, options);
    FAIL("a mixed database baked without a joint map");
  } catch (const bake::BakeError& e) {
    const std::string what = e.what();
    CHECK(what.find("cmu-daz/088/88_01.bvh") != std::string::npos);
    CHECK(what.find("first joint that differs is the root") != std::string::npos);
    CHECK(what.find("'CC_Base_Hip'") != std::string::npos);
    CHECK(what.find("--joint-map") != std::string::npos);
  }
  // A joint renamed deep in the tree is the one named.
  tools::BvhClip clip = read_clip(test::mocap_dir() / "cmu-iclone/001/001_01.bvh");
  const Skeleton canonical = skeleton_of(clip);
  for (tools::BvhJoint& j : clip.joints) {
    if (j.name == "CC_Base_L_Forearm") j.name = "CC_Base_L_Elbow";
  }
  const std::string difference = bake::hierarchy_difference(canonical, skeleton_of(clip));
  CHECK(difference.find("'CC_Base_L_Forearm'") != std::string::npos);
  CHECK(difference.find("'CC_Base_L_Elbow'") != std::string::npos);
}

TEST_CASE("every cmu-iclone clip bakes into one database, calibrated from a synthesised T-pose") {
  const auto src = sources({"cmu-iclone/*"});
  REQUIRE(src.size() == 35);
  bake::BakeOptions options;
  options.fit_global_model = false;
  bake::BakeReport report;
  const tools::BlobBytes bytes = bake::bake_database(src, options, &report);
  const BlobView view = verify(bytes);
  CHECK(report.calibration_source == bake::TPoseSource::kSynthesised);
  const std::uint32_t source =
      (view.info().flags & blob::kInfoFlagCalibrationSourceMask) >> blob::kInfoCalibrationSourceShift;
  CHECK(source == 3u);
  int folded = 0;
  for (const bake::BakeClipReport& c : report.clips) folded += c.folded_root_joints;
  CHECK(folded == 3);  // 002_01..03 carry RL_BoneRoot above CC_Base_Hip
  Skeleton skeleton;
  Pose tpose;
  REQUIRE(view.load_skeleton(&skeleton) == Result::ok);
  REQUIRE(view.load_calibration_pose(&tpose) == Result::ok);
  const bake::LimbJoints limbs = bake::preset_limbs(skeleton);
  std::string why;
  CHECK_MESSAGE(bake::is_tpose(skeleton, tpose, limbs, {2.0f, 2.0f}, &why), why);
  // Palms down: each thumb lies forward (+Z) of its hand, the feet on the floor.
  const std::vector<Vec3> p = world_positions(skeleton, tpose);
  for (const char* thumb_hand : {"CC_Base_L_Thumb1:CC_Base_L_Hand", "CC_Base_R_Thumb1:CC_Base_R_Hand"}) {
    const std::string pair = thumb_hand;
    const JointIndex thumb = skeleton.find(pair.substr(0, pair.find(':')));
    const JointIndex hand = skeleton.find(pair.substr(pair.find(':') + 1));
    REQUIRE(thumb != kNoJoint);
    CHECK(p[static_cast<std::size_t>(thumb)].z() > p[static_cast<std::size_t>(hand)].z() + 0.01f);
  }
  float lowest = 1.0f;
  for (const Vec3& v : p) lowest = std::min(lowest, v.y());
  CHECK(lowest == doctest::Approx(0.0).epsilon(1e-4));
  CHECK(p[static_cast<std::size_t>(limbs.head)].y() > 1.4f);   // standing up
  CHECK(p[static_cast<std::size_t>(limbs.lhand)].x() > 0.5f);  // left on +X
}

namespace {

std::vector<Quat> world_rotations(const Skeleton& skeleton, const Pose& pose) {
  std::vector<Transform> world(static_cast<std::size_t>(skeleton.joint_count()));
  ForwardKinematicsJob fk{&skeleton, &pose, world};
  REQUIRE(fk.run() == Result::ok);
  std::vector<Quat> out;
  for (const Transform& t : world) out.push_back(t.rotation);
  return out;
}

float angle_deg(const Quat& a, const Quat& b) { return radians_to_degrees(a.angularDistance(b)); }

}  // namespace

TEST_CASE("a synthesised T-pose turns legs that point up at rest through the side: their front stays in front") {
  // Every bone along +Y at rest, as cmu-iclone's, with offsets a little off the axis either way:
  // the least rotation of a thigh onto straight down left its twist to those few millimetres.
  for (const float tilt : {-0.003f, 0.0f, 0.003f}) {
    CAPTURE(tilt);
    Skeleton s;
    JointIndex hip = 0, spine = 0, head = 0, lthigh = 0, lshin = 0, lfoot = 0, rthigh = 0, rshin = 0, rfoot = 0;
    JointIndex lcollar = 0, lupper = 0, lfore = 0, lhand = 0, rcollar = 0, rupper = 0, rfore = 0, rhand = 0;
    REQUIRE(s.add_joint("hip", kNoJoint, Vec3(0.0f, 1.0f, 0.0f), &hip) == Result::ok);
    REQUIRE(s.add_joint("lthigh", hip, Vec3(0.1f, -0.02f, 0.0f), &lthigh) == Result::ok);
    REQUIRE(s.add_joint("lshin", lthigh, Vec3(tilt, 0.45f, -tilt), &lshin) == Result::ok);
    REQUIRE(s.add_joint("lfoot", lshin, Vec3(-tilt, 0.45f, tilt), &lfoot) == Result::ok);
    REQUIRE(s.add_joint("ltoe", lfoot, Vec3(0.0f, 0.14f, 0.0f)) == Result::ok);
    REQUIRE(s.add_joint("rthigh", hip, Vec3(-0.1f, -0.02f, 0.0f), &rthigh) == Result::ok);
    REQUIRE(s.add_joint("rshin", rthigh, Vec3(-tilt, 0.45f, tilt), &rshin) == Result::ok);
    REQUIRE(s.add_joint("rfoot", rshin, Vec3(tilt, 0.45f, -tilt), &rfoot) == Result::ok);
    REQUIRE(s.add_joint("rtoe", rfoot, Vec3(0.0f, 0.14f, 0.0f)) == Result::ok);
    REQUIRE(s.add_joint("spine", hip, Vec3(0.0f, 0.1f, tilt), &spine) == Result::ok);
    REQUIRE(s.add_joint("head", spine, Vec3(0.0f, 0.5f, 0.0f), &head) == Result::ok);
    REQUIRE(s.add_joint("headtop", head, Vec3(0.0f, 0.2f, 0.0f)) == Result::ok);
    REQUIRE(s.add_joint("lcollar", spine, Vec3(0.05f, 0.4f, 0.0f), &lcollar) == Result::ok);
    REQUIRE(s.add_joint("lupper", lcollar, Vec3(tilt, 0.15f, 0.0f), &lupper) == Result::ok);
    REQUIRE(s.add_joint("lfore", lupper, Vec3(0.0f, 0.3f, tilt), &lfore) == Result::ok);
    REQUIRE(s.add_joint("lhand", lfore, Vec3(-tilt, 0.25f, 0.0f), &lhand) == Result::ok);
    REQUIRE(s.add_joint("lfinger", lhand, Vec3(0.0f, 0.1f, 0.0f)) == Result::ok);
    REQUIRE(s.add_joint("rcollar", spine, Vec3(-0.05f, 0.4f, 0.0f), &rcollar) == Result::ok);
    REQUIRE(s.add_joint("rupper", rcollar, Vec3(-tilt, 0.15f, 0.0f), &rupper) == Result::ok);
    REQUIRE(s.add_joint("rfore", rupper, Vec3(0.0f, 0.3f, -tilt), &rfore) == Result::ok);
    REQUIRE(s.add_joint("rhand", rfore, Vec3(tilt, 0.25f, 0.0f), &rhand) == Result::ok);
    REQUIRE(s.add_joint("rfinger", rhand, Vec3(0.0f, 0.1f, 0.0f)) == Result::ok);
    bake::LimbJoints limbs;
    limbs.pelvis = hip;
    limbs.lhand = lhand;
    limbs.rhand = rhand;
    limbs.lfoot = lfoot;
    limbs.rfoot = rfoot;
    limbs.head = head;
    const Pose tpose = bake::synthesise_tpose(s, limbs);
    std::string why;
    CHECK_MESSAGE(bake::is_tpose(s, tpose, limbs, {2.0f, 2.0f}, &why), why);
    const std::vector<Quat> world = world_rotations(s, tpose);
    for (JointIndex j : {lthigh, lshin, rthigh, rshin}) {
      CAPTURE(s.name(j));
      const Vec3 front = world[static_cast<std::size_t>(j)] * Vec3::UnitZ();
      CHECK(front.z() > 0.99f);  // the rest pose's front (+Z) still forward: turned about +Z
    }
    for (JointIndex j : {lfoot, rfoot}) {
      CAPTURE(s.name(j));
      const Vec3 side = world[static_cast<std::size_t>(j)] * Vec3::UnitX();
      CHECK(side.x() < -0.99f);  // the foot turned about its side axis only: its top up
    }
    // Arms and spine: the least rotation, as before (about +Z for the arms, +X for the spine).
    CHECK((world[static_cast<std::size_t>(lupper)] * Vec3::UnitZ()).z() > 0.99f);
    CHECK((world[static_cast<std::size_t>(rupper)] * Vec3::UnitZ()).z() > 0.99f);
    CHECK((world[static_cast<std::size_t>(head)] * Vec3::UnitX()).x() > 0.99f);
  }
}

TEST_CASE("cmu-iclone's synthesised T-pose has the legs of its clips: thighs, shins and feet near a standing frame") {
  // The IK-only method keeps the calibration T-pose's twist of every limb bone, and the clips
  // mapped through it (the joint map) inherit it: a thigh turned ~150 degrees about itself gave
  // IK only a 55-67 degree rotation error on this family (docs/results.md).
  const tools::BvhClip clip = read_clip(test::mocap_dir() / "cmu-iclone/001/001_01.bvh");
  const Skeleton skeleton = skeleton_of(clip);
  const bake::LimbJoints limbs = bake::preset_limbs(skeleton);
  REQUIRE(limbs.complete(skeleton));
  bake::TPoseSource source = bake::TPoseSource::kClipFrame;
  const Pose tpose = bake::skeleton_tpose(skeleton, limbs, &source);
  REQUIRE(source == bake::TPoseSource::kSynthesised);
  std::vector<JointIndex> legs;
  for (JointIndex foot : {limbs.lfoot, limbs.rfoot}) {
    legs.push_back(foot);
    legs.push_back(skeleton.parent(foot));
    legs.push_back(skeleton.parent(skeleton.parent(foot)));
  }
  // The frame nearest the T-pose's legs (standing), and each leg bone's local rotation there.
  float best = 1e9f;
  std::vector<float> at_best;
  for (int f = 0; f < clip.frame_count; f += 5) {
    Pose pose;
    REQUIRE(tools::bvh_frame_to_pose(clip, f, 0.01f, pose) == Result::ok);
    std::vector<float> angles;
    float sum = 0.0f;
    for (JointIndex j : legs) {
      const auto k = static_cast<std::size_t>(j);
      angles.push_back(angle_deg(pose.local_rotations[k], tpose.local_rotations[k]));
      sum += angles.back();
    }
    if (sum < best) {
      best = sum;
      at_best = angles;
    }
  }
  // There thighs 12-17 and feet 13-14 degrees off, calves 26-31 (this walk never straightens
  // the knee); before, thighs 150-155 and feet 105-114.
  REQUIRE(at_best.size() == legs.size());
  for (std::size_t i = 0; i < legs.size(); ++i) {
    CAPTURE(skeleton.name(legs[i]));
    CHECK(at_best[i] < 45.0f);
  }
}

TEST_CASE("a cmu-daz bake says nothing new: its T-pose is a clip's frame") {
  bake::BakeOptions options;
  options.fit_global_model = false;
  bake::BakeReport report;
  const tools::BlobBytes bytes = bake::bake_database(sources({"cmu-daz/088/88_01.bvh"}), options, &report);
  const BlobView view = verify(bytes);
  CHECK(report.calibration_source == bake::TPoseSource::kClipFrame);
  CHECK(view.info().flags == blob::kInfoFlagHasCalibrationPose);
  for (const bake::BakeClipReport& c : report.clips) CHECK_FALSE(c.retargeted);
  CHECK(view.retargeting().empty());  // no RTGT: the blob keeps its format 1.0 bytes
  CHECK(view.header().format_minor == 0);
}

TEST_CASE("families mix through the built-in joint map: cmu-iclone clips on the cmu-daz skeleton") {
  std::vector<bake::BakeSource> src = sources({"cmu-daz/088/88_01.bvh"});
  src.push_back(sources({"cmu-iclone/003/003_01.bvh"})[0]);
  bake::BakeOptions options;
  options.fit_global_model = false;
  options.joint_map = "builtin";
  bake::BakeReport report;
  const tools::BlobBytes bytes = bake::bake_database(src, options, &report);
  const BlobView view = verify(bytes);
  REQUIRE(report.clips.size() == 2);
  CHECK(report.clips[1].through_map);
  CHECK(view.info().joint_count == 43u);
  // Walking on the daz body: feet as high above the floor as in the clip (at daz size), within
  // what the daz T-pose's own leg angles carry over (its right knee is bent 14 degrees, thigh 8
  // forward: a raised right leg lifts the daz foot up to 12 cm above the clip's), and the head
  // above the hips.
  Skeleton skeleton;
  REQUIRE(view.load_skeleton(&skeleton) == Result::ok);
  Pose daz_tpose;
  REQUIRE(view.load_calibration_pose(&daz_tpose) == Result::ok);
  // Standing, a daz thigh turns as in its T-pose: the clip's thighs relative to cmu-iclone's
  // synthesised T-pose carry no turn about themselves (before, that T-pose's thighs were turned
  // ~150 degrees about themselves, and so were the mapped daz thighs).
  float nearest_thigh_deg[2] = {180.0f, 180.0f};
  const bake::LimbJoints limbs = bake::preset_limbs(skeleton);
  const tools::BvhClip iclone = read_clip(test::mocap_dir() / "cmu-iclone/003/003_01.bvh");
  const Skeleton iclone_skeleton = skeleton_of(iclone);
  const bake::LimbJoints iclone_limbs = bake::preset_limbs(iclone_skeleton);
  const blob::ClipRecord& clip = view.clips()[view.clips().size() - 1];
  for (std::uint32_t i = 0; i < clip.pose_count; i += 20) {
    CAPTURE(i);
    Pose pose, source;
    REQUIRE(view.load_pose(clip.first_pose + i, &pose) == Result::ok);
    REQUIRE(tools::bvh_frame_to_pose(iclone, static_cast<int>(clip.source_frame_offset + i), 0.01f, source) ==
            Result::ok);
    const std::vector<Vec3> p = world_positions(skeleton, pose), q = world_positions(iclone_skeleton, source);
    for (const auto& [foot, iclone_foot] :
         {std::pair{limbs.lfoot, iclone_limbs.lfoot}, std::pair{limbs.rfoot, iclone_limbs.rfoot}}) {
      CHECK(std::abs(p[static_cast<std::size_t>(foot)].y() -
                     report.clips[1].scale * q[static_cast<std::size_t>(iclone_foot)].y()) < 0.13f);
    }
    for (int side = 0; side < 2; ++side) {
      const auto thigh =
          static_cast<std::size_t>(skeleton.parent(skeleton.parent(side == 0 ? limbs.lfoot : limbs.rfoot)));
      nearest_thigh_deg[side] =
          std::min(nearest_thigh_deg[side], angle_deg(pose.local_rotations[thigh], daz_tpose.local_rotations[thigh]));
    }
    CHECK(p[static_cast<std::size_t>(limbs.head)].y() > p[static_cast<std::size_t>(limbs.pelvis)].y() + 0.3f);
  }
  CHECK(nearest_thigh_deg[0] < 30.0f);
  CHECK(nearest_thigh_deg[1] < 30.0f);
}

TEST_CASE("joint map files: JOINT BONE lines, comments, and errors that name the line") {
  const bake::JointMap map = bake::parse_joint_map("# daz\nhip Hips\nlHand = LeftHand  # the left hand\n\n", "m.txt");
  CHECK(map.bone_of("hip") == "Hips");
  CHECK(map.bone_of("lHand") == "LeftHand");
  CHECK(map.bone_of("rHand").empty());
  CHECK_THROWS_WITH_AS(bake::parse_joint_map("hip\n", "m.txt"), doctest::Contains("m.txt:1"), bake::BakeError);
  CHECK_THROWS_WITH_AS(bake::parse_joint_map("hip Hips\nhip Spine\n", "m.txt"), doctest::Contains("m.txt:2"),
                       bake::BakeError);
  CHECK_THROWS_AS(bake::parse_joint_map("# nothing\n", "m.txt"), bake::BakeError);
}

TEST_CASE("CMU's ASF/AMC clips bake like BVH: two subjects, the second retargeted, sensors from the preset") {
  const std::filesystem::path dir = test::mocap_dir() / "cmu-hahne/asf-amc";
  // The ASF of each AMC is found by CMU's naming (01_01.amc -> 01.asf); units are the ASF's.
  const std::vector<bake::BakeSource> src = {{"asf-amc/01_01.amc", dir / "01_01.amc", 0.0, false, 0.01f, {}},
                                             {"asf-amc/11_01.amc", dir / "11_01.amc", 0.0, false, 0.01f, {}}};
  bake::BakeOptions options;
  options.fit_global_model = false;
  bake::BakeReport report;
  const tools::BlobBytes bytes = bake::bake_database(src, options, &report);  // the view reads these
  const BlobView view = verify(bytes);
  REQUIRE(report.clips.size() == 2);
  CHECK_FALSE(report.clips[0].retargeted);
  CHECK(report.clips[1].retargeted);
  CHECK_FALSE(report.clips[1].through_map);
  CHECK(report.clips[1].scale > 0.8f);
  CHECK(report.clips[1].scale < 1.25f);
  CHECK(report.clips[0].poses == 1376);  // 2751 frames at 120 Hz, resampled to 60
  CHECK(view.joint_count() == 31);
  REQUIRE(view.retargeting().size() == 2);
  CHECK(view.retargeting()[1].scale == report.clips[1].scale);
  // The cmu-hahne preset knows the ASF names: the pelvis is the root, the hands the wrists.
  SensorSet sensors;
  REQUIRE(view.load_sensor_set(&sensors) == Result::ok);
  const auto joint_of = [&](const char* sensor) {
    return std::string(
        view.joints()[static_cast<std::size_t>(sensors.sensors[static_cast<std::size_t>(sensors.find(sensor))].joint)]
            .name.data());
  };
  CHECK(joint_of("pelvis") == "root");
  CHECK(joint_of("lhand") == "lwrist");
  CHECK(joint_of("rankle") == "rfoot");
  // No T-pose frame and legs 20 degrees out at rest: a synthesised calibration T-pose.
  CHECK(report.calibration_source == bake::TPoseSource::kSynthesised);
  // Standing height in metres: CMU units of 0.0254 / 0.45 m.
  Pose pose;
  Skeleton skeleton;
  REQUIRE(view.load_skeleton(&skeleton) == Result::ok);
  REQUIRE(view.load_calibration_pose(&pose) == Result::ok);
  const std::vector<Vec3> p = world_positions(skeleton, pose);
  CHECK(p[static_cast<std::size_t>(skeleton.find("head"))].y() == doctest::Approx(1.6).epsilon(0.1));
}
