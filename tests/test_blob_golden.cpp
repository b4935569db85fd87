// Golden blobs guard the format (docs/blob-format.md, "Golden files"): the committed
// tests/data/golden/blob_v1.bin must verify and answer fixed queries with the recorded
// neighbours (which also equal brute force), on every architecture the tests run on (the aarch64
// build runs this under QEMU: baked on x86-64, same answers on aarch64); and baking the same
// dataset today must reproduce its bytes exactly, so any format change has to bump the version
// and add a new golden file.
//
// Regenerate (only together with a format version bump):
//   SPARSECAP_WRITE_GOLDEN=tests/data/golden/blob_v1.bin build/tests/test_blob_golden
//   SPARSECAP_PRINT_GOLDEN_EXPECTED=1 build/tests/test_blob_golden   (prints kExpected)
#include <doctest/doctest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "blob_test_support.h"
#include "sparsecap/core/blob.h"
#include "sparsecap/core/global_pose_model.h"
#include "sparsecap/core/knn.h"
#include "sparsecap/core/sensor_features.h"
#include "sparsecap/tools/blob_builder.h"
#include "sparsecap/tools/synthetic_database.h"

namespace {

using namespace sparsecap;

constexpr const char* kGoldenV1 = SPARSECAP_SOURCE_DIR "/tests/data/golden/blob_v1.bin";
constexpr const char* kGoldenV1_1 = SPARSECAP_SOURCE_DIR "/tests/data/golden/blob_v1_1.bin";
constexpr const char* kGoldenV1_2 = SPARSECAP_SOURCE_DIR "/tests/data/golden/blob_v1_2.bin";
constexpr const char* kGoldenV1_3 = SPARSECAP_SOURCE_DIR "/tests/data/golden/blob_v1_3.bin";
constexpr int kK = 8;
constexpr int kHeldOutQueries = 12;
constexpr int kPoseQueries = 4;

/// The fixed dataset of the version 1 golden blob. Never change it: add a new one instead.
tools::SyntheticDatabaseOptions golden_v1_dataset() {
  tools::SyntheticDatabaseOptions o;
  o.pose_count = 256;
  o.sensor_count = 3;
  o.latent_dimension = 5;
  o.spectrum_decay = 0.8;
  o.noise = 0.02;
  o.clip_length = 64;
  o.joint_count = 8;
  o.animated_joint_count = 5;
  o.calibration_pose = true;
  o.seed = 2026;
  return o;
}
tools::BlobBuildOptions golden_v1_build() {
  tools::BlobBuildOptions b;
  b.explained_variance = 0.95;
  b.min_pca_dimension = 4;
  b.max_pca_dimension = 10;
  b.pca_dimension = 0;
  b.leaf_size = 8;
  b.constant_rotation_tolerance = 0.0f;
  return b;
}

/// Held-out queries, then database poses 0, 85, 170, 255 exactly.
std::vector<float> golden_queries(const tools::BlobContents& c) {
  std::vector<float> q = tools::make_synthetic_queries(golden_v1_dataset(), c, kHeldOutQueries, 7);
  const auto dim = static_cast<std::size_t>(c.feature_dimension());
  for (int i = 0; i < kPoseQueries; ++i) {
    const std::size_t pose = static_cast<std::size_t>(i) * 85;
    q.insert(q.end(), c.features.begin() + static_cast<std::ptrdiff_t>(pose * dim),
             c.features.begin() + static_cast<std::ptrdiff_t>((pose + 1) * dim));
  }
  return q;
}

// Recorded from the first run (x86-64) and checked against brute force on every run.
constexpr std::uint32_t kExpected[kHeldOutQueries + kPoseQueries][kK] = {
#include "data/golden/blob_v1_expected.inc"
};

std::vector<std::byte> read_file(const char* path) {
  std::ifstream in(path, std::ios::binary);
  REQUIRE_MESSAGE(in.good(), "cannot read " << path);
  const std::vector<char> chars((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  std::vector<std::byte> bytes(chars.size());
  std::memcpy(bytes.data(), chars.data(), chars.size());
  return bytes;
}

/// The committed golden's bytes, checked equal to a blob built today (written to the file the
/// environment variable write_env names first, when it is set: regenerating).
std::vector<std::byte> golden_bytes_equal_to(const tools::BlobBytes& built, const char* path, const char* write_env) {
  if (const char* out = std::getenv(write_env)) {
    tools::write_blob_file(out, built);
    MESSAGE("wrote " << out << " (" << built.size() << " bytes)");
  }
  std::vector<std::byte> file = read_file(path);
  REQUIRE(built.size() == file.size());
  CHECK(std::equal(built.begin(), built.end(), file.begin()));
  return file;
}

}  // namespace

TEST_CASE("the committed version 1 golden blob verifies and answers the recorded neighbours") {
  const std::vector<std::byte> file = read_file(kGoldenV1);
  CHECK(file.size() < 100 * 1024);
  test::AlignedBlob golden(file);
  BlobView v;
  BlobErrorDetail error;
  const Result r = verify_blob(golden.cbytes(), BlobVerifyLevel::kFull, &v, &error);
  char text[256];
  format_blob_error(error, text);
  INFO(text);
  REQUIRE(r == Result::ok);
  CHECK(v.header().format_major == 1);
  CHECK(v.header().format_minor == 0);
  CHECK(v.pose_count() == 256);
  CHECK(v.joint_count() == 8);
  CHECK(v.feature_dimension() == 36);
  CHECK(v.clips().size() == 4);
  CHECK(v.has_calibration_pose());

  // The queries come from the same generator on this machine (IEEE arithmetic only).
  const tools::BlobContents contents = tools::make_synthetic_database(golden_v1_dataset());
  const std::vector<float> queries = golden_queries(contents);
  const auto dim = static_cast<std::size_t>(v.feature_dimension());
  const bool print = std::getenv("SPARSECAP_PRINT_GOLDEN_EXPECTED") != nullptr;
  for (int i = 0; i < kHeldOutQueries + kPoseQueries; ++i) {
    const std::span<const float> q(queries.data() + static_cast<std::size_t>(i) * dim, dim);
    std::array<Neighbour, kK> tree, brute;
    REQUIRE(test::tree_neighbours(v, q, tree) == Result::ok);
    REQUIRE(test::brute_force_neighbours(v, q, brute) == Result::ok);
    std::string row = "    {";
    for (int j = 0; j < kK; ++j) {
      const auto s = static_cast<std::size_t>(j);
      CHECK(tree[s].pose == brute[s].pose);
      CHECK(tree[s].distance_sq == brute[s].distance_sq);
      CHECK(tree[s].pose == kExpected[i][j]);
      row += std::to_string(tree[s].pose) + (j + 1 < kK ? ", " : "},");
    }
    if (print) std::fprintf(stderr, "%s\n", row.c_str());
    if (i >= kHeldOutQueries) {
      CHECK(tree[0].pose == static_cast<std::uint32_t>(i - kHeldOutQueries) * 85);
      CHECK(tree[0].distance_sq == 0.0f);
    }
  }
}

TEST_CASE("baking the version 1 dataset today reproduces the golden bytes") {
  const tools::BlobContents contents = tools::make_synthetic_database(golden_v1_dataset());
  const tools::BlobBytes built = tools::build_blob(contents, golden_v1_build());
  if (const char* out = std::getenv("SPARSECAP_WRITE_GOLDEN")) {
    tools::write_blob_file(out, built);
    MESSAGE("wrote " << out << " (" << built.size() << " bytes)");
  }
  const std::vector<std::byte> file = read_file(kGoldenV1);
  REQUIRE(built.size() == file.size());
  std::size_t first_difference = built.size();
  for (std::size_t i = 0; i < built.size(); ++i) {
    if (built[i] != file[i]) {
      first_difference = i;
      break;
    }
  }
  INFO("first differing byte at offset " << first_difference);
  CHECK(first_difference == built.size());
}

// Format 1.1: the version 1 dataset plus a second calibration T-pose (CALX). Regenerate with
//   SPARSECAP_WRITE_GOLDEN_1_1=tests/data/golden/blob_v1_1.bin build/tests/test_blob_golden
namespace {
/// The version 1 dataset plus a second calibration T-pose (CALX).
tools::BlobContents golden_v1_1_contents() {
  tools::BlobContents contents = tools::make_synthetic_database(golden_v1_dataset());
  REQUIRE(contents.calibration_pose.has_value());
  Pose other = *contents.calibration_pose;
  other.local_rotations[2] = (Quat(Eigen::AngleAxisf(0.2f, Vec3::UnitZ())) * other.local_rotations[2]).normalized();
  contents.more_calibration_poses.push_back(other);
  return contents;
}
}  // namespace

TEST_CASE("format 1.1 golden: CALX, read back, and reproduced by today's builder") {
  const tools::BlobContents contents = golden_v1_1_contents();
  const Pose& other = contents.more_calibration_poses.front();
  const tools::BlobBytes built = tools::build_blob(contents, golden_v1_build());
  const std::vector<std::byte> file = golden_bytes_equal_to(built, kGoldenV1_1, "SPARSECAP_WRITE_GOLDEN_1_1");
  test::AlignedBlob golden(file);
  BlobView view;
  REQUIRE(verify_blob(golden.cbytes(), BlobVerifyLevel::kFull, &view) == Result::ok);
  CHECK(view.calibration_pose_count() == 2);
  Pose loaded;
  REQUIRE(view.load_calibration_pose(1, &loaded) == Result::ok);
  CHECK(rotation_angle_between(loaded.local_rotations[2], other.local_rotations[2]) < 1e-6f);
  // The 1.0 golden is still read, with its one calibration pose.
  test::AlignedBlob golden_1_0(read_file(kGoldenV1));
  BlobView old;
  REQUIRE(verify_blob(golden_1_0.cbytes(), BlobVerifyLevel::kFull, &old) == Result::ok);
  CHECK(old.calibration_pose_count() == 1);
}

// Format 1.2: the 1.1 dataset plus a global pose model with fixed (not fitted) numbers, so the
// bytes are the same on every machine. Regenerate with
//   SPARSECAP_WRITE_GOLDEN_1_2=tests/data/golden/blob_v1_2.bin build/tests/test_blob_golden
namespace {

tools::GlobalModelContents golden_v1_2_model(const tools::BlobContents& contents) {
  tools::GlobalModelContents g;
  constexpr int kFeatures = 16;
  const int dim = contents.feature_dimension();
  g.joints = {1, 2, 4};
  for (const JointIndex j : g.joints)
    g.mean_rotations.push_back(contents.calibration_pose->local_rotations[static_cast<std::size_t>(j)]);
  for (int r = 0; r < kFeatures; ++r) {
    for (int k = 0; k < dim; ++k) g.projection.push_back(0.25f * static_cast<float>((r * 7 + k * 3) % 11 - 5) / 5.0f);
    g.phases.push_back(0.375f * static_cast<float>(r));
  }
  const int outputs = 3 * static_cast<int>(g.joints.size());
  for (int r = 0; r <= kFeatures; ++r) {
    for (int o = 0; o < outputs; ++o) g.coefficients.push_back(0.01f * static_cast<float>((r * 5 + o) % 9 - 4));
  }
  g.record.seed = 7;
  g.record.bandwidth = 2.0f;
  g.record.bandwidth_factor = 1.5f;
  g.record.ridge = 1e-5f;
  g.record.validation_rotation_deg = 4.5f;
  g.record.candidate_count = 2;
  g.record.candidate_ridge = {1e-5f, 1e-4f};
  g.record.candidate_rotation_deg = {4.5f, 5.25f};
  g.record.training_count = 128;
  g.record.validation_count = 32;
  return g;
}

}  // namespace

TEST_CASE("format 1.2 golden: the global pose model, evaluated as documented, reproduced by today's builder") {
  tools::BlobContents contents = golden_v1_1_contents();
  contents.global_model = golden_v1_2_model(contents);
  const tools::BlobBytes built = tools::build_blob(contents, golden_v1_build());
  const std::vector<std::byte> file = golden_bytes_equal_to(built, kGoldenV1_2, "SPARSECAP_WRITE_GOLDEN_1_2");
  test::AlignedBlob golden(file);
  BlobView view;
  REQUIRE(verify_blob(golden.cbytes(), BlobVerifyLevel::kFull, &view) == Result::ok);
  CHECK(view.header().format_minor == blob::kMinorWithGlobalModel);
  // The model is optional to older readers; CALX is not.
  CHECK(test::entry_of(file, blob::SectionId::kGlobalCoefficients).flags == 0);
  CHECK(test::entry_of(file, blob::SectionId::kCalibrationPoses).flags == blob::kSectionFlagRequired);
  REQUIRE(view.has_global_model());
  const tools::GlobalModelContents& g = *contents.global_model;

  // The runtime against the formula of blob::GlobalModelRecord, in double precision.
  const int dim = view.feature_dimension();
  std::vector<float> x(static_cast<std::size_t>(view.feature_stride()), 0.0f);
  for (int k = 0; k < dim; ++k) x[static_cast<std::size_t>(k)] = 0.1f * static_cast<float>(k % 7) - 0.3f;
  GlobalPoseModelScratch scratch;
  Pose pose = *contents.calibration_pose;
  REQUIRE(GlobalPoseModelJob{&view.global_model(), x, &scratch, &pose}.run() == Result::ok);
  const std::size_t features = g.feature_count(), outputs = 3 * g.joints.size();
  for (std::size_t i = 0; i < g.joints.size(); ++i) {
    double y[3];
    for (std::size_t c = 0; c < 3; ++c) {
      const std::size_t o = 3 * i + c;
      y[c] = g.coefficients[features * outputs + o];
      for (std::size_t r = 0; r < features; ++r) {
        double dot = g.phases[r];
        for (int k = 0; k < dim; ++k)
          dot += double{g.projection[r * static_cast<std::size_t>(dim) + static_cast<std::size_t>(k)]} *
                 x[static_cast<std::size_t>(k)];
        y[c] += std::cos(dot) * g.coefficients[r * outputs + o];
      }
    }
    const Quat expected = (g.mean_rotations[i] * rotation_exp(Vec3(static_cast<float>(y[0]), static_cast<float>(y[1]),
                                                                   static_cast<float>(y[2]))))
                              .normalized();
    CHECK(rotation_angle_between(pose.local_rotations[static_cast<std::size_t>(g.joints[i])], expected) < 1e-4f);
  }
  // A joint outside the model keeps its rotation.
  CHECK(pose.local_rotations[3].coeffs() == contents.calibration_pose->local_rotations[3].coeffs());
  // Short inputs are refused.
  CHECK(GlobalPoseModelJob{&view.global_model(), std::span<const float>(x).first(4), &scratch, &pose}.run() ==
        Result::invalid_argument);
  // The older goldens still verify.
  for (const char* older : {kGoldenV1, kGoldenV1_1}) {
    test::AlignedBlob b(read_file(older));
    BlobView v;
    CHECK(verify_blob(b.cbytes(), BlobVerifyLevel::kFull, &v) == Result::ok);
    CHECK_FALSE(v.has_global_model());
  }
}

// Format 1.3: the 1.2 contents plus the bake's retargeting record (RTGT) and a calibration
// T-pose source in INFO's flags. Regenerate with
//   SPARSECAP_WRITE_GOLDEN_1_3=tests/data/golden/blob_v1_3.bin build/tests/test_blob_golden
namespace {

tools::BlobContents golden_v1_3_contents() {
  tools::BlobContents contents = golden_v1_1_contents();
  contents.global_model = golden_v1_2_model(contents);
  contents.calibration_pose_source = 2;  // the skeleton's rest pose
  contents.retargeting = {{"subject-a/walk.bvh", false, false, 0, 1.0f, 0.0f, 0.0f},
                          {"subject-b/walk.bvh", true, false, 1, 0.9375f, 0.125f, 0.03125f},
                          {"other-family/run.bvh", true, true, 0, 1.0625f, 0.25f, 0.1875f}};
  return contents;
}

}  // namespace

TEST_CASE("format 1.3 golden: RTGT and the calibration source, read back, skipped by a 1.2 reader's rules") {
  const tools::BlobContents contents = golden_v1_3_contents();
  const tools::BlobBytes built = tools::build_blob(contents, golden_v1_build());
  const std::vector<std::byte> file = golden_bytes_equal_to(built, kGoldenV1_3, "SPARSECAP_WRITE_GOLDEN_1_3");
  test::AlignedBlob golden(file);
  BlobView view;
  REQUIRE(verify_blob(golden.cbytes(), BlobVerifyLevel::kFull, &view) == Result::ok);
  CHECK(view.header().format_minor == blob::kMinorWithRetargeting);
  const std::uint32_t source =
      (view.info().flags & blob::kInfoFlagCalibrationSourceMask) >> blob::kInfoCalibrationSourceShift;
  CHECK(source == 2u);
  // Informative: an older reader skips it rather than refusing the blob.
  CHECK(test::entry_of(file, blob::SectionId::kRetargeting).flags == 0);
  REQUIRE(view.retargeting().size() == 3);
  const blob::RetargetRecord& b = view.retargeting()[1];
  CHECK(std::string(b.name.data()) == "subject-b/walk.bvh");
  CHECK(b.flags == blob::kRetargetFlagRetargeted);
  CHECK(b.scale == 0.9375f);
  CHECK(b.bone_spread == 0.125f);
  CHECK(b.bone_spread_scaled == 0.03125f);
  CHECK(b.folded_root_joints == 1);
  CHECK(view.retargeting()[0].flags == 0);
  CHECK(view.retargeting()[2].flags == (blob::kRetargetFlagRetargeted | blob::kRetargetFlagThroughMap));
  // A 1.2 reader sees a newer minor: it skips the optional RTGT and does not check INFO's flags,
  // which is what stamping 1.3 buys. Emulated: RTGT renamed to an id this reader does not know.
  test::AlignedBlob renamed(file);
  blob::SectionEntry e = test::entry_of(renamed.bytes(), blob::SectionId::kRetargeting);
  e.id = blob::fourcc('R', 'T', 'G', '?');
  test::write_at(renamed.bytes(), test::entry_offset(renamed.bytes(), blob::SectionId::kRetargeting), e);
  blob::FileHeader h = test::header_of(renamed.bytes());
  h.format_minor = blob::kFormatMinor + 1;
  test::write_at(renamed.bytes(), 0, h);
  test::refresh_checksums(renamed.bytes());
  BlobView skipped;
  REQUIRE(verify_blob(renamed.cbytes(), BlobVerifyLevel::kFull, &skipped) == Result::ok);
  CHECK(skipped.unknown_section_count() == 1);
  CHECK(skipped.retargeting().empty());
  // The same contents without RTGT and with source 0 stay a 1.2 blob, byte for byte.
  tools::BlobContents plain = contents;
  plain.retargeting.clear();
  plain.calibration_pose_source = 0;
  const tools::BlobBytes v1_2 = tools::build_blob(plain, golden_v1_build());
  const std::vector<std::byte> file_1_2 = read_file(kGoldenV1_2);
  CHECK(std::equal(v1_2.begin(), v1_2.end(), file_1_2.begin(), file_1_2.end()));
  // The older goldens still verify, without RTGT.
  for (const char* older : {kGoldenV1, kGoldenV1_1, kGoldenV1_2}) {
    test::AlignedBlob o(read_file(older));
    BlobView v;
    CHECK(verify_blob(o.cbytes(), BlobVerifyLevel::kFull, &v) == Result::ok);
    CHECK(v.retargeting().empty());
  }
}

// The seed corpus of the blob fuzz target (tests/fuzz/corpus/blob/): the golden, small valid
// variants and a few broken ones. Regenerate with
//   SPARSECAP_WRITE_FUZZ_CORPUS=tests/fuzz/corpus/blob build/tests/test_blob_golden
// Without the variable the test checks that the valid seeds still verify.
namespace {

tools::BlobContents small_contents(std::uint32_t poses, int sensors, int joints, int animated, bool calibration) {
  tools::SyntheticDatabaseOptions o;
  o.pose_count = poses;
  o.sensor_count = sensors;
  o.latent_dimension = 3;
  o.joint_count = joints;
  o.animated_joint_count = animated;
  o.clip_length = poses / 2 + 1;
  o.calibration_pose = calibration;
  o.seed = 99;
  return tools::make_synthetic_database(o);
}

tools::BlobBytes small_blob(const tools::BlobContents& contents, int leaf) {
  tools::BlobBuildOptions b = golden_v1_build();
  b.leaf_size = leaf;
  return tools::build_blob(contents, b);
}

tools::BlobBytes small_blob(std::uint32_t poses, int sensors, int joints, int animated, bool calibration, int leaf) {
  return small_blob(small_contents(poses, sensors, joints, animated, calibration), leaf);
}

}  // namespace

TEST_CASE("fuzz seed corpus") {
  struct Seed {
    std::string name;
    std::vector<std::byte> bytes;
    bool valid;
  };
  std::vector<Seed> seeds;
  const auto add = [&](const std::string& name, std::span<const std::byte> b, bool valid) {
    seeds.push_back({name, std::vector<std::byte>(b.begin(), b.end()), valid});
  };
  const std::vector<std::byte> golden = read_file(kGoldenV1);
  add("golden_v1", golden, true);
  const tools::BlobBytes tiny = small_blob(12, 1, 2, 1, true, 2);
  add("tiny_v1", tiny, true);
  const tools::BlobBytes plain = small_blob(40, 2, 3, 3, false, 4);
  add("no_calibration_v1", plain, true);
  add("golden_v1_2", read_file(kGoldenV1_2), true);
  add("golden_v1_3", read_file(kGoldenV1_3), true);
  {
    // A newer minor version with an optional section this reader does not know.
    test::AlignedBlob b(tiny);
    blob::FileHeader h = test::header_of(b.bytes());
    h.format_minor = blob::kFormatMinor + 1;
    test::write_at(b.bytes(), 0, h);
    blob::SectionEntry e = test::entry_of(b.bytes(), blob::SectionId::kCalibrationPose);
    e.id = blob::fourcc('X', 'T', 'R', 'A');
    e.flags = 0;
    test::write_at(b.bytes(), test::entry_offset(b.bytes(), blob::SectionId::kCalibrationPose), e);
    const std::uint64_t info_at = test::entry_of(b.bytes(), blob::SectionId::kInfo).offset;
    blob::DatabaseInfo info = test::read_at<blob::DatabaseInfo>(b.bytes(), info_at);
    info.flags = 0;
    test::write_at(b.bytes(), info_at, info);
    test::refresh_checksums(b.bytes());
    add("newer_minor_unknown_section", b.cbytes(), true);
  }
  {
    // The smallest blob with RTGT, so that mutations reach its checks quickly.
    tools::BlobContents contents = small_contents(12, 1, 2, 1, false);
    contents.retargeting = {{"a", false, false, 0, 1.0f, 0.0f, 0.0f}, {"b", true, true, 1, 0.5f, 0.25f, 0.125f}};
    add("tiny_retargeted_v1_3", small_blob(contents, 2), true);
  }
  add("truncated_golden", std::span<const std::byte>(golden).first(3000), false);
  {
    test::AlignedBlob b(tiny);
    const std::uint64_t tree = test::entry_of(b.bytes(), blob::SectionId::kTreeNodes).offset;
    blob::TreeNodeRecord root = test::read_at<blob::TreeNodeRecord>(b.bytes(), tree);
    root.right_child = 0;
    test::write_at(b.bytes(), tree, root);
    test::refresh_checksums(b.bytes());
    add("cyclic_tree", b.cbytes(), false);
  }
  if (const char* dir = std::getenv("SPARSECAP_WRITE_FUZZ_CORPUS")) {
    for (const Seed& s : seeds) tools::write_blob_file(std::string(dir) + "/" + s.name, s.bytes);
    MESSAGE("wrote " << seeds.size() << " seeds to " << std::string(dir));
  }
  for (const Seed& s : seeds) {
    test::AlignedBlob b(s.bytes);
    BlobView v;
    INFO(s.name);
    CHECK(succeeded(verify_blob(b.cbytes(), BlobVerifyLevel::kFull, &v)) == s.valid);
    if (s.name == "newer_minor_unknown_section") CHECK(v.unknown_section_count() == 1);
  }
}
