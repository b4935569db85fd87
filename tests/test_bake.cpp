// The bake on real shared clips: clip selection, trimming, mirroring, corrupt-frame removal,
// skeleton mismatch errors, runtime features equal to baked features, kNN equal to brute force.
#include <doctest/doctest.h>

#include <algorithm>
#include <random>
#include <vector>

#include "sparsecap/bake/bake.h"
#include "sparsecap/core/blob.h"
#include "sparsecap/core/forward_kinematics.h"
#include "sparsecap/core/knn.h"
#include "sparsecap/core/sensor_features.h"
#include "sparsecap/tools/clip_manifest.h"
#include "test_support.h"

using namespace sparsecap;

namespace {

tools::ClipManifest manifest() {
  const tools::ClipManifestResult m = tools::read_clip_manifest(test::mocap_dir() / "clips.tsv");
  REQUIRE(m.ok());
  return m.manifest;
}

std::vector<bake::BakeSource> sources(const std::vector<std::string>& includes) {
  return bake::select_sources(manifest(), includes, {});
}

BlobView verify(const tools::BlobBytes& bytes) {
  BlobView view;
  BlobErrorDetail error;
  const Result r = verify_blob(bytes, BlobVerifyLevel::kFull, &view, &error);
  std::array<char, 256> text{};
  (void)format_blob_error(error, text);
  INFO(text.data());
  REQUIRE(r == Result::ok);
  return view;
}

}  // namespace

TEST_CASE("manifest globs select clips") {
  const auto selected = bake::select_sources(manifest(), {"cmu-daz/*"}, {"cmu-daz/135/*"});
  CHECK(selected.size() == 67 - 8);
  for (const auto& s : selected) {
    CHECK(s.name.rfind("cmu-daz/", 0) == 0);
    CHECK(s.name.find("/135/") == std::string::npos);
  }
  CHECK_THROWS_AS(bake::select_sources(manifest(), {"nothing/*"}, {}), bake::BakeError);
}

TEST_CASE("a small cmu-daz database: trimming, mirroring, calibration pose, features and kNN") {
  const auto src = sources({"cmu-daz/088/88_0[1-3].bvh"});
  REQUIRE(src.size() == 2);  // 88_01 and 88_03 (there is no 88_02)
  bake::BakeOptions options;
  bake::BakeReport report;
  const tools::BlobBytes bytes = bake::bake_database(src, options, &report);
  const BlobView view = verify(bytes);

  // 60 Hz clips: frames 0..9 dropped (T-pose and blend-in), the rest kept one to one.
  CHECK(report.poses == (203 - 10) + (355 - 10));
  CHECK(view.pose_count() == report.poses);
  CHECK(view.clips().size() == 2);
  CHECK(report.have_calibration_pose);
  REQUIRE(view.has_calibration_pose());

  Skeleton skeleton;
  REQUIRE(view.load_skeleton(&skeleton) == Result::ok);
  SensorSet set;
  REQUIRE(view.load_sensor_set(&set) == Result::ok);
  CHECK(set.count == 5);
  CHECK(skeleton.name(set.sensors[1].joint) == "lHand");

  // The calibration pose is the cmu-daz T-pose: hands 1.244 m apart.
  Pose tpose;
  REQUIRE(view.load_calibration_pose(&tpose) == Result::ok);
  std::vector<Transform> world(static_cast<std::size_t>(skeleton.joint_count()));
  ForwardKinematicsJob fk{&skeleton, &tpose, world};
  REQUIRE(fk.run() == Result::ok);
  const float hands = (world[static_cast<std::size_t>(skeleton.find("lHand"))].translation -
                       world[static_cast<std::size_t>(skeleton.find("rHand"))].translation)
                          .norm();
  CHECK(hands == doctest::Approx(1.244).epsilon(0.01));
  // In the heading frame of the T-pose the left hand is at +X (the character faces +Z).
  const Transform heading = world_from_heading({world[0].translation, world[0].rotation}, set.pelvis_forward_local);
  const Vec3 lhand_h = heading.inverse() * world[static_cast<std::size_t>(skeleton.find("lHand"))].translation;
  CHECK(lhand_h.x() > 0.5f);

  // The runtime feature path reproduces the baked features of any pose with two predecessors.
  std::mt19937 rng(7);
  const auto d = static_cast<std::size_t>(view.feature_dimension());
  for (int trial = 0; trial < 50; ++trial) {
    const auto pose = static_cast<std::uint32_t>(rng() % view.pose_count());
    std::uint32_t p1 = 0, p2 = 0;
    if (view.pose_in_same_clip(pose, -1, &p1) != Result::ok || view.pose_in_same_clip(pose, -2, &p2) != Result::ok)
      continue;
    std::array<std::array<SensorSample, kMaxSensors>, 3> samples{};
    const std::uint32_t ids[3] = {pose, p1, p2};
    for (int h = 0; h < 3; ++h) {
      Pose p;
      REQUIRE(view.load_pose(ids[h], &p) == Result::ok);
      ForwardKinematicsJob job{&skeleton, &p, world};
      REQUIRE(job.run() == Result::ok);
      for (int s = 0; s < set.count; ++s) {
        const Transform& t = world[static_cast<std::size_t>(set.sensors[static_cast<std::size_t>(s)].joint)];
        samples[static_cast<std::size_t>(h)][static_cast<std::size_t>(s)] = {t.translation, t.rotation};
      }
    }
    const auto n = static_cast<std::size_t>(set.count);
    std::vector<float> raw(d), standardised(d);
    SensorFeatureJob features{
        &set, {samples[0].data(), n}, {samples[1].data(), n}, {samples[2].data(), n}, 1.0f / 60.0f, raw};
    REQUIRE(features.run() == Result::ok);
    REQUIRE(view.standardise(raw, standardised) == Result::ok);
    const float* stored = view.feature_row(view.inverse_permutation()[pose]);
    float worst = 0;
    for (std::size_t k = 0; k < d; ++k) worst = std::max(worst, std::abs(stored[k] - standardised[k]));
    CHECK(worst < 2e-3f);
  }

  // kNN on real features: the tree search equals brute force for k = 1..32.
  std::normal_distribution<float> noise(0.0f, 0.3f);
  for (int trial = 0; trial < 100; ++trial) {
    const float* row = view.feature_row(static_cast<std::uint32_t>(rng() % view.pose_count()));
    std::vector<float> query(row, row + d);
    for (float& q : query) q += noise(rng);
    const int k = 1 + trial % kMaxNeighbours;
    std::array<Neighbour, kMaxNeighbours> tree{}, brute{};
    KnnSearchJob search{&view, query, k, 0.0f, 0, tree};
    BruteForceKnnJob reference{&view, query, k, brute, nullptr, {}};
    REQUIRE(search.run() == Result::ok);
    REQUIRE(reference.run() == Result::ok);
    for (int i = 0; i < k; ++i) {
      CHECK(tree[static_cast<std::size_t>(i)].pose == brute[static_cast<std::size_t>(i)].pose);
      CHECK(tree[static_cast<std::size_t>(i)].distance_sq == brute[static_cast<std::size_t>(i)].distance_sq);
    }
  }

  SUBCASE("mirroring doubles the database") {
    bake::BakeOptions mirrored = options;
    mirrored.mirror = true;
    bake::BakeReport mirrored_report;
    const tools::BlobBytes mirrored_bytes = bake::bake_database(src, mirrored, &mirrored_report);
    const BlobView mirrored_view = verify(mirrored_bytes);
    CHECK(mirrored_report.poses == 2 * report.poses);
    CHECK(mirrored_view.clips().size() == 4);
  }
  SUBCASE("120 Hz clips are resampled to the database rate") {
    const auto fast = sources({"cmu-daz/014/14_37.bvh"});  // 504 frames at 120 Hz, no T-pose
    bake::BakeReport fast_report;
    (void)bake::bake_database(fast, options, &fast_report);
    CHECK(fast_report.poses == 252);  // 503 intervals at 120 Hz = 4.19 s -> 252 samples at 60 Hz
  }
}

TEST_CASE("corrupt head frames are dropped and counted") {
  const auto src = sources({"cmu-daz/salsa-060-061/salsa_07.bvh"});
  bake::BakeReport report;
  const tools::BlobBytes bytes = bake::bake_database(src, {}, &report);
  (void)verify(bytes);
  // mocap/README.md: the head is turned ~180 degrees in 39 % of salsa_07.
  CHECK(report.dropped_head_frames > 2072 * 30 / 100);
  CHECK(report.dropped_head_frames < 2072 * 50 / 100);
  CHECK(report.poses == static_cast<std::size_t>(2072 - 10 - report.dropped_head_frames));
}

TEST_CASE("clips with different skeletons are an error that names the clip") {
  std::vector<bake::BakeSource> src = sources({"cmu-daz/088/88_01.bvh"});
  const auto other = sources({"cmu-hahne/001/01_01.bvh"});
  src.push_back(other[0]);
  try {
    (void)bake::bake_database(src, {});
    FAIL("a mixed database baked");
  } catch (const bake::BakeError& e) {
    CHECK(std::string(e.what()).find("cmu-hahne/001/01_01.bvh") != std::string::npos);
  }
}

TEST_CASE("sensor presets and explicit sensors") {
  const auto src = sources({"cmu-hahne/131/131_01.bvh"});
  bake::BakeOptions options;
  options.sensors = {"pelvis", "rhand"};
  bake::BakeReport report;
  const tools::BlobBytes bytes = bake::bake_database(src, options, &report);
  const BlobView view = verify(bytes);
  SensorSet set;
  REQUIRE(view.load_sensor_set(&set) == Result::ok);
  Skeleton skeleton;
  REQUIRE(view.load_skeleton(&skeleton) == Result::ok);
  CHECK(set.count == 2);
  CHECK(skeleton.name(set.sensors[1].joint) == "RightWrist");  // the 3dsMax-friendly naming
  options.sensors = {"lhand", "pelvis"};
  CHECK_THROWS_AS((void)bake::bake_database(src, options), bake::BakeError);
  options.sensors = {"pelvis", "wing=NoSuchJoint"};
  CHECK_THROWS_AS((void)bake::bake_database(src, options), bake::BakeError);
}

TEST_CASE("max_poses keeps an even subsample of the poses, clip by clip") {
  const auto src = sources({"cmu-daz/088/88_0[1-3].bvh"});
  const tools::BlobBytes full_bytes = bake::bake_database(src, {});
  const BlobView full = verify(full_bytes);
  bake::BakeOptions options;
  options.max_poses = 100;
  const tools::BlobBytes bytes = bake::bake_database(src, options);
  const BlobView cut = verify(bytes);
  REQUIRE(cut.pose_count() == 100);
  REQUIRE(cut.clips().size() == 2);
  CHECK(cut.clips()[0].pose_count + cut.clips()[1].pose_count == 100);
  // Kept pose j is pose floor(j * n / 100) of the full database.
  const std::uint32_t n = full.pose_count();
  Pose kept, original;
  for (std::uint32_t j = 0; j < 100; ++j) {
    REQUIRE(cut.load_pose(j, &kept) == Result::ok);
    REQUIRE(full.load_pose(static_cast<std::uint32_t>(std::uint64_t{j} * n / 100), &original) == Result::ok);
    CHECK((kept.local_translations[0] - original.local_translations[0]).norm() == 0.0f);
    CHECK(kept.local_rotations[5].isApprox(original.local_rotations[5]));
  }
  // A cap above the pose count keeps everything.
  options.max_poses = n + 1;
  CHECK(verify(bake::bake_database(src, options)).pose_count() == n);
}
