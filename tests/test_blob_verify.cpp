// The blob verifier rejects every kind of corruption with its specific error (and a detail
// naming the section), never with a crash: run under ASan/UBSan in CI. Edits that sit behind a
// checksum are made with the checksums refreshed afterwards, so the deeper checks are reached.
#include <doctest/doctest.h>

#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <random>
#include <string>

#include "blob_test_support.h"
#include "sparsecap/bake/global_model_fit.h"
#include "sparsecap/core/blob.h"
#include "sparsecap/core/knn.h"
#include "sparsecap/platform/database.h"
#include "sparsecap/platform/mapped_file.h"
#include "sparsecap/tools/blob_builder.h"
#include "sparsecap/tools/synthetic_database.h"

namespace {

using namespace sparsecap;
using blob::SectionId;
using test::AlignedBlob;
using test::entry_of;
using test::entry_offset;
using test::read_at;
using test::write_at;

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();

const tools::BlobBytes& good_blob() {
  static const tools::BlobBytes bytes = [] {
    tools::SyntheticDatabaseOptions o;
    o.pose_count = 600;
    o.sensor_count = 2;
    o.latent_dimension = 6;
    o.joint_count = 6;
    o.animated_joint_count = 4;
    o.clip_length = 200;
    tools::BlobBuildOptions build;
    build.leaf_size = 8;
    tools::BlobContents contents = tools::make_synthetic_database(o);
    // A second calibration T-pose (CALX, format 1.1), so every corruption below covers it too.
    REQUIRE(contents.calibration_pose.has_value());
    Pose other = *contents.calibration_pose;
    other.local_rotations[1] = (Quat(Eigen::AngleAxisf(0.1f, Vec3::UnitX())) * other.local_rotations[1]).normalized();
    contents.more_calibration_poses.push_back(other);
    // And a small global pose model (format 1.2), for the same reason.
    bake::GlobalModelFitOptions fit;
    fit.feature_count = 32;
    fit.validation_every = 3;
    contents.global_model = bake::fit_global_model(contents, fit);
    // And the bake's retargeting record (format 1.3).
    contents.retargeting = {{"a.bvh", false, false, 0, 1.0f, 0.0f, 0.0f},
                            {"b.bvh", true, false, 2, 0.91f, 0.1f, 0.02f},
                            {"c.bvh", true, true, 0, 1.2f, 0.3f, 0.2f}};
    return tools::build_blob(contents, build);
  }();
  return bytes;
}

std::span<const std::byte> good() { return {good_blob().data(), good_blob().size()}; }

struct Outcome {
  Result result;
  BlobErrorDetail detail;
};

Outcome verify_bytes(std::span<const std::byte> bytes, BlobVerifyLevel level = BlobVerifyLevel::kFull,
                     std::size_t misalignment = 0) {
  AlignedBlob copy(bytes, misalignment);
  BlobView view;
  Outcome o{Result::ok, {}};
  o.result = verify_blob(copy.cbytes(), level, &view, &o.detail);
  CHECK(view.valid() == succeeded(o.result));
  if (failed(o.result)) {
    char text[256];
    CHECK(format_blob_error(o.detail, text) > 0);
  }
  return o;
}

/// A copy of the good blob, edited, checksums refreshed (unless told not to), verified.
Outcome verify_edited(const std::function<void(std::span<std::byte>)>& edit,
                      BlobVerifyLevel level = BlobVerifyLevel::kFull, bool refresh = true) {
  AlignedBlob copy(good());
  edit(copy.bytes());
  if (refresh) test::refresh_checksums(copy.bytes());
  BlobView view;
  Outcome o{Result::ok, {}};
  o.result = verify_blob(copy.cbytes(), level, &view, &o.detail);
  if (succeeded(o.result)) {
    // A blob that passes must be usable: one query, one pose.
    std::array<Neighbour, 4> out;
    std::vector<float> q(static_cast<std::size_t>(view.feature_dimension()), 0.25f);
    KnnSearchJob job;
    job.blob = &view;
    job.query = q;
    job.k = 4;
    job.out_neighbours = out;
    CHECK(job.run() == Result::ok);
    Pose p;
    CHECK(view.load_pose(view.pose_count() - 1, &p) == Result::ok);
  }
  return o;
}

std::uint64_t data_offset(SectionId id) { return entry_of(good(), id).offset; }
blob::DatabaseInfo info_of(std::span<const std::byte> b) {
  return read_at<blob::DatabaseInfo>(b, entry_of(b, SectionId::kInfo).offset);
}
void set_info(std::span<std::byte> b, const blob::DatabaseInfo& info) {
  write_at(b, entry_of(b, SectionId::kInfo).offset, info);
}

#define CHECK_REJECTS(outcome_expr, expected_code, expected_section)                \
  do {                                                                              \
    const Outcome outcome_ = (outcome_expr);                                        \
    char text_[256];                                                                \
    format_blob_error(outcome_.detail, text_);                                      \
    INFO(text_);                                                                    \
    CHECK(outcome_.result == (expected_code));                                      \
    CHECK(outcome_.detail.code == (expected_code));                                 \
    CHECK(outcome_.detail.section == static_cast<std::uint32_t>(expected_section)); \
  } while (false)

}  // namespace

TEST_CASE("the good blob verifies at both levels") {
  REQUIRE(good().size() > 0);
  CHECK(verify_bytes(good()).result == Result::ok);
  CHECK(verify_bytes(good(), BlobVerifyLevel::kStructure).result == Result::ok);
  CHECK(verify_edited([](std::span<std::byte>) {}).result == Result::ok);
}

TEST_CASE("buffers that are empty, misaligned or not given are rejected") {
  CHECK(verify_bytes({}).result == Result::blob_truncated);
  BlobView view;
  CHECK(verify_blob({}, BlobVerifyLevel::kFull, &view) == Result::blob_truncated);
  CHECK(verify_blob(good(), BlobVerifyLevel::kFull, nullptr) == Result::invalid_argument);
  for (const std::size_t misalignment : {1u, 4u, 8u, 16u, 32u}) {
    CHECK_REJECTS(verify_bytes(good(), BlobVerifyLevel::kFull, misalignment), Result::blob_misaligned, 0);
  }
}

TEST_CASE("truncation at and inside every section is blob_truncated") {
  const blob::FileHeader h = test::header_of(good());
  std::vector<std::uint64_t> lengths = {1,
                                        8,
                                        64,
                                        127,
                                        128,
                                        h.section_table_offset + 1,
                                        h.section_table_offset + h.section_count * 64 - 1,
                                        good().size() - 1};
  for (const SectionId id : blob::kKnownSections) {
    const blob::SectionEntry e = entry_of(good(), id);
    for (const std::uint64_t at :
         {e.offset - 1, e.offset, e.offset + 1, e.offset + e.size / 2, e.offset + e.size - 1, e.offset + e.size}) {
      if (at < good().size()) lengths.push_back(at);
    }
  }
  for (const std::uint64_t length : lengths) {
    INFO("length " << length);
    CHECK_REJECTS(verify_bytes(good().first(static_cast<std::size_t>(length))), Result::blob_truncated, 0);
  }
}

TEST_CASE("a flipped byte anywhere in a section is a checksum mismatch of that section") {
  for (const SectionId id : blob::kKnownSections) {
    const blob::SectionEntry e = entry_of(good(), id);
    for (const std::uint64_t at : {e.offset, e.offset + e.size / 2, e.offset + e.size - 1}) {
      const auto flip = [at](std::span<std::byte> b) { b[at] ^= std::byte{0x40}; };
      INFO("section offset " << e.offset << " byte " << at);
      CHECK_REJECTS(verify_edited(flip, BlobVerifyLevel::kFull, false), Result::blob_checksum_mismatch, id);
      const bool bulk = id == SectionId::kFeatures || id == SectionId::kReducedPoints || id == SectionId::kPoses;
      const Outcome structure = verify_edited(flip, BlobVerifyLevel::kStructure, false);
      if (bulk) {
        // The structure level does not read the bulk arrays' bytes; it stays memory safe.
        CHECK((structure.result == Result::ok || structure.result == Result::blob_bad_tree));
      } else {
        CHECK(structure.result == Result::blob_checksum_mismatch);
      }
    }
  }
}

TEST_CASE("a flipped byte in the header or the section table") {
  for (std::size_t at = 0; at < sizeof(blob::FileHeader); ++at) {
    INFO("header byte " << at);
    const Outcome o =
        verify_edited([at](std::span<std::byte> b) { b[at] ^= std::byte{0x01}; }, BlobVerifyLevel::kFull, false);
    if (at < 8) {
      CHECK(o.result == Result::blob_bad_magic);
    } else if (at < 10) {
      CHECK(o.result == Result::blob_bad_version);
    } else if (at >= 12 && at < 16) {
      CHECK(o.result == Result::blob_wrong_endianness);
    } else {
      CHECK(o.result == Result::blob_checksum_mismatch);
    }
  }
  const blob::FileHeader h = test::header_of(good());
  for (std::uint64_t at = h.section_table_offset; at < h.section_table_offset + h.section_count * 64; at += 7) {
    CHECK_REJECTS(
        verify_edited([at](std::span<std::byte> b) { b[at] ^= std::byte{0x80}; }, BlobVerifyLevel::kFull, false),
        Result::blob_checksum_mismatch, 0);
  }
  // Padding is covered by no checksum, but must be zero.
  std::uint64_t padding = 0;
  for (const SectionId id : blob::kKnownSections) {
    const blob::SectionEntry e = entry_of(good(), id);
    if ((e.offset + e.size) % 64 != 0) padding = e.offset + e.size;
  }
  REQUIRE(padding != 0);
  CHECK(verify_edited([padding](std::span<std::byte> b) { b[padding] = std::byte{1}; }, BlobVerifyLevel::kFull, false)
            .result == Result::blob_bad_value);
}

TEST_CASE("random corruption never crashes and single flips never pass") {
  std::mt19937_64 rng(7);
  std::uniform_int_distribution<std::size_t> where(0, good().size() - 1);
  std::uniform_int_distribution<int> value(0, 255);
  for (int i = 0; i < 300; ++i) {
    const std::size_t at = where(rng);
    const Outcome o =
        verify_edited([&](std::span<std::byte> b) { b[at] ^= std::byte{1}; }, BlobVerifyLevel::kFull, false);
    INFO("byte " << at);
    CHECK(failed(o.result));
  }
  // Several random bytes, checksums refreshed: deeper checks must cope with anything.
  int passed = 0;
  for (int i = 0; i < 600; ++i) {
    const int edits = 1 + i % 8;
    std::vector<std::pair<std::size_t, int>> changes;
    for (int e = 0; e < edits; ++e) changes.emplace_back(where(rng), value(rng));
    for (const BlobVerifyLevel level : {BlobVerifyLevel::kStructure, BlobVerifyLevel::kFull}) {
      const Outcome o = verify_edited(
          [&](std::span<std::byte> b) {
            for (const auto& [at, v] : changes) b[at] = static_cast<std::byte>(v);
          },
          level, true);
      passed += succeeded(o.result) ? 1 : 0;
    }
  }
  MESSAGE(passed << " of 1200 randomly edited (checksum-refreshed) blobs still verified and answered a query");
}

TEST_CASE("header fields") {
  using H = blob::FileHeader;
  const auto header_edit = [](auto mutate, bool refresh = true) {
    return verify_edited(
        [&](std::span<std::byte> b) {
          H h = test::header_of(b);
          mutate(h);
          write_at(b, 0, h);
        },
        BlobVerifyLevel::kFull, refresh);
  };
  CHECK_REJECTS(header_edit([](H& h) { h.magic[0] = 'X'; }, false), Result::blob_bad_magic, 0);
  CHECK_REJECTS(header_edit([](H& h) { h.endian_marker = 0x04030201u; }, false), Result::blob_wrong_endianness, 0);
  CHECK_REJECTS(header_edit([](H& h) { h.format_major = 2; }, false), Result::blob_bad_version, 0);
  CHECK_REJECTS(header_edit([](H& h) { h.format_major = 0; }), Result::blob_bad_version, 0);
  CHECK_REJECTS(header_edit([](H& h) { h.header_checksum ^= 1; }, false), Result::blob_checksum_mismatch, 0);
  CHECK_REJECTS(header_edit([](H& h) { h.size_of_float = 8; }), Result::blob_bad_header, 0);
  CHECK_REJECTS(header_edit([](H& h) { h.size_of_index = 8; }), Result::blob_bad_header, 0);
  CHECK_REJECTS(header_edit([](H& h) { h.section_alignment = 32; }), Result::blob_bad_header, 0);
  CHECK_REJECTS(header_edit([](H& h) { h.file_size += 64; }), Result::blob_truncated, 0);
  CHECK_REJECTS(header_edit([](H& h) { h.file_size -= 64; }), Result::blob_bad_header, 0);
  CHECK_REJECTS(header_edit([](H& h) { h.flags = 1; }), Result::blob_bad_header, 0);
  CHECK_REJECTS(header_edit([](H& h) { h.reserved[5] = 1; }), Result::blob_bad_header, 0);
  CHECK(header_edit([](H& h) {
          h.format_minor = blob::kFormatMinor + 1;  // a newer minor may use reserved fields
          h.reserved[5] = 1;
        }).result == Result::ok);
  CHECK_REJECTS(header_edit([](H& h) { h.section_count = 0; }), Result::blob_bad_section_table, 0);
  CHECK_REJECTS(header_edit([](H& h) { h.section_count = blob::kMaxSections + 1; }), Result::blob_bad_section_table, 0);
  CHECK_REJECTS(header_edit([](H& h) { h.section_count = 0xffffffffu; }), Result::blob_bad_section_table, 0);
  CHECK_REJECTS(header_edit([](H& h) { h.section_table_offset = 136; }), Result::blob_misaligned, 0);
  CHECK_REJECTS(header_edit([](H& h) { h.section_table_offset = 192; }), Result::blob_bad_section_table, 0);
  CHECK_REJECTS(header_edit([](H& h) { h.section_table_offset = 1ull << 62; }), Result::blob_section_out_of_range, 0);
  CHECK_REJECTS(header_edit([](H& h) { h.section_table_offset = ~std::uint64_t{63}; }),
                Result::blob_section_out_of_range, 0);
  // A table checksum that disagrees, in a header whose own checksum agrees.
  const Outcome table = verify_edited(
      [](std::span<std::byte> b) {
        H h = test::header_of(b);
        h.section_table_checksum ^= 1;
        h.header_checksum = blob::blob_hash64({reinterpret_cast<const std::byte*>(&h), offsetof(H, header_checksum)});
        write_at(b, 0, h);
      },
      BlobVerifyLevel::kFull, false);
  CHECK(table.result == Result::blob_checksum_mismatch);
  CHECK(table.detail.offset == test::header_of(good()).section_table_offset);
}

TEST_CASE("section table: bad offsets, sizes, counts, ids and versions") {
  using E = blob::SectionEntry;
  const std::uint64_t size = good().size();
  const auto edit = [](SectionId id, auto mutate) {
    return verify_edited([&](std::span<std::byte> b) {
      E e = entry_of(b, id);
      mutate(e);
      write_at(b, entry_offset(b, id), e);
    });
  };
  CHECK_REJECTS(edit(SectionId::kFeatures, [](E& e) { e.offset += 4; }), Result::blob_misaligned, SectionId::kFeatures);
  CHECK_REJECTS(edit(SectionId::kFeatures, [](E& e) { e.offset -= 64; }), Result::blob_bad_section_table,
                SectionId::kFeatures);
  CHECK_REJECTS(edit(SectionId::kFeatures, [](E& e) { e.offset += 64; }), Result::blob_bad_section_table,
                SectionId::kFeatures);
  CHECK_REJECTS(edit(SectionId::kFeatures, [size](E& e) { e.offset = blob::round_up(size, 64) + 64; }),
                Result::blob_section_out_of_range, SectionId::kFeatures);
  CHECK_REJECTS(edit(SectionId::kPoses, [](E& e) { e.offset = ~std::uint64_t{63}; }), Result::blob_section_out_of_range,
                SectionId::kPoses);
  CHECK_REJECTS(edit(SectionId::kPoses,
                     [](E& e) {
                       e.element_count = 1ull << 40;
                       e.size = e.element_count * e.element_size;
                     }),
                Result::blob_section_out_of_range, SectionId::kPoses);
  // Sizes whose product overflows 64 bits.
  CHECK_REJECTS(edit(SectionId::kFeatures,
                     [](E& e) {
                       e.element_count = 1ull << 60;
                       e.element_size = 256;
                       e.size = 0;
                     }),
                Result::blob_bad_section_table, SectionId::kFeatures);
  CHECK_REJECTS(edit(SectionId::kFeatures, [](E& e) { e.size += 64; }), Result::blob_bad_section_table,
                SectionId::kFeatures);
  CHECK_REJECTS(edit(SectionId::kFeatures, [](E& e) { e.element_size = 0; }), Result::blob_bad_section_table,
                SectionId::kFeatures);
  CHECK_REJECTS(edit(SectionId::kTreeNodes, [](E& e) { e.id = static_cast<std::uint32_t>(SectionId::kFeatures); }),
                Result::blob_bad_section_table, SectionId::kFeatures);
  CHECK_REJECTS(edit(SectionId::kTreeNodes, [](E& e) { e.version = 2; }), Result::blob_bad_version,
                SectionId::kTreeNodes);
  CHECK_REJECTS(edit(SectionId::kTreeNodes, [](E& e) { e.reserved[3] = 1; }), Result::blob_bad_section_table,
                SectionId::kTreeNodes);
  CHECK_REJECTS(edit(SectionId::kTreeNodes, [](E& e) { e.flags = 6; }), Result::blob_bad_section_table,
                SectionId::kTreeNodes);
  // Element counts and sizes that disagree with INFO (the table itself is consistent).
  CHECK_REJECTS(edit(SectionId::kPermutation,
                     [](E& e) {
                       e.element_size = 2;
                       e.element_count *= 2;
                     }),
                Result::blob_bad_count, SectionId::kPermutation);
  // An unknown section: an error in a blob of this minor version...
  static constexpr std::uint32_t extra = blob::fourcc('X', 'T', 'R', 'A');
  CHECK_REJECTS(edit(SectionId::kCalibrationPose, [](E& e) { e.id = extra; }), Result::blob_bad_section_table, extra);
  // ...reported and skipped in a newer minor unless marked required.
  const auto newer = [](SectionId id, bool required, bool clear_calibration) {
    return verify_edited([=](std::span<std::byte> b) {
      blob::FileHeader h = test::header_of(b);
      h.format_minor = blob::kFormatMinor + 1;
      write_at(b, 0, h);
      E e = entry_of(b, id);
      e.id = extra;
      e.flags = required ? blob::kSectionFlagRequired : 0;
      write_at(b, entry_offset(b, id), e);
      if (clear_calibration) {
        const std::uint64_t at = entry_of(b, SectionId::kInfo).offset;
        blob::DatabaseInfo info = read_at<blob::DatabaseInfo>(b, at);
        info.flags = 0;
        write_at(b, at, info);
      }
    });
  };
  CHECK_REJECTS(newer(SectionId::kCalibrationPoses, true, false), Result::blob_unsupported_section, extra);
  CHECK(newer(SectionId::kCalibrationPoses, false, false).result == Result::ok);
  // CALI unknown leaves CALX without its first pose: rejected.
  CHECK_REJECTS(newer(SectionId::kCalibrationPose, false, true), Result::blob_missing_section,
                SectionId::kCalibrationPose);
  CHECK_REJECTS(newer(SectionId::kFeatures, false, false), Result::blob_missing_section, SectionId::kFeatures);
  {
    AlignedBlob copy(good());
    blob::FileHeader h = test::header_of(copy.bytes());
    h.format_minor = blob::kFormatMinor + 1;
    write_at(copy.bytes(), 0, h);
    E e = entry_of(copy.bytes(), SectionId::kCalibrationPoses);
    e.id = extra;
    e.flags = 0;
    write_at(copy.bytes(), entry_offset(copy.bytes(), SectionId::kCalibrationPoses), e);
    test::refresh_checksums(copy.bytes());
    BlobView view;
    REQUIRE(verify_blob(copy.cbytes(), BlobVerifyLevel::kFull, &view) == Result::ok);
    CHECK(view.unknown_section_count() == 1);
    CHECK(view.has_calibration_pose());
    CHECK(view.calibration_pose_count() == 1);
  }
}

TEST_CASE("INFO: huge and inconsistent counts") {
  using I = blob::DatabaseInfo;
  const auto edit = [](auto mutate) {
    return verify_edited([&](std::span<std::byte> b) {
      I info = info_of(b);
      mutate(info);
      set_info(b, info);
    });
  };
  const SectionId s = SectionId::kInfo;
  CHECK_REJECTS(edit([](I& i) { i.pose_count = 0xffffffffu; }), Result::blob_bad_count, s);
  CHECK_REJECTS(edit([](I& i) { i.pose_count = 0; }), Result::blob_bad_count, s);
  CHECK_REJECTS(edit([](I& i) { i.pose_count += 1; }), Result::blob_bad_count, SectionId::kFeatures);
  CHECK_REJECTS(edit([](I& i) { i.joint_count = 1000; }), Result::blob_bad_count, s);
  CHECK_REJECTS(edit([](I& i) { i.animated_joint_count = i.joint_count + 1; }), Result::blob_bad_count, s);
  CHECK_REJECTS(edit([](I& i) { i.clip_count = 0; }), Result::blob_bad_count, s);
  CHECK_REJECTS(edit([](I& i) { i.clip_count = i.pose_count + 1; }), Result::blob_bad_count, s);
  CHECK_REJECTS(edit([](I& i) { i.feature_dimension = 1000; }), Result::blob_bad_count, s);
  CHECK_REJECTS(edit([](I& i) { i.feature_stride += 8; }), Result::blob_bad_count, s);
  CHECK_REJECTS(edit([](I& i) { i.pca_dimension = 40; }), Result::blob_bad_count, s);
  CHECK_REJECTS(edit([](I& i) { i.tree_dimension += 1; }), Result::blob_bad_count, s);
  CHECK_REJECTS(edit([](I& i) { i.node_count += 2; }), Result::blob_bad_count, s);
  CHECK_REJECTS(edit([](I& i) {
                  i.leaf_count += 1;
                  i.node_count += 2;
                }),
                Result::blob_bad_count, SectionId::kTreeNodes);
  CHECK_REJECTS(edit([](I& i) { i.tree_depth = blob::kMaxTreeDepth + 1; }), Result::blob_bad_count, s);
  CHECK_REJECTS(edit([](I& i) { i.tree_depth -= 1; }), Result::blob_bad_tree, SectionId::kTreeNodes);
  CHECK_REJECTS(edit([](I& i) { i.max_leaf_size = 0; }), Result::blob_bad_count, s);
  CHECK_REJECTS(edit([](I& i) { i.max_leaf_size = 1; }), Result::blob_bad_tree, SectionId::kTreeNodes);
  CHECK_REJECTS(edit([](I& i) { i.flags = 6; }), Result::blob_bad_value, s);
  CHECK_REJECTS(edit([](I& i) { i.flags = 0; }), Result::blob_bad_count, SectionId::kCalibrationPose);
  CHECK_REJECTS(edit([](I& i) { i.explained_variance = kNaN; }), Result::blob_bad_value, s);
  CHECK_REJECTS(edit([](I& i) { i.component_variance[i.pca_dimension] = 1.0f; }), Result::blob_bad_value, s);
  CHECK_REJECTS(edit([](I& i) { i.reserved[0] = 1; }), Result::blob_bad_value, s);
}

TEST_CASE("skeleton, sensor set, normalisation and projection") {
  const std::uint64_t skel = data_offset(SectionId::kSkeleton);
  const auto joint_edit = [skel](int j, auto mutate) {
    return verify_edited([&](std::span<std::byte> b) {
      const std::uint64_t at = skel + static_cast<std::uint64_t>(j) * sizeof(blob::JointRecord);
      blob::JointRecord r = read_at<blob::JointRecord>(b, at);
      mutate(r);
      write_at(b, at, r);
    });
  };
  using J = blob::JointRecord;
  const SectionId sk = SectionId::kSkeleton;
  CHECK_REJECTS(joint_edit(3, [](J& r) { r.parent = 3; }), Result::blob_bad_skeleton, sk);
  CHECK_REJECTS(joint_edit(3, [](J& r) { r.parent = -2; }), Result::blob_bad_skeleton, sk);
  CHECK_REJECTS(joint_edit(0, [](J& r) { r.parent = 0; }), Result::blob_bad_skeleton, sk);
  CHECK_REJECTS(joint_edit(2, [](J& r) { r.name.fill('a'); }), Result::blob_bad_skeleton, sk);
  CHECK_REJECTS(joint_edit(2, [](J& r) { r.name.fill('\0'); }), Result::blob_bad_skeleton, sk);
  CHECK_REJECTS(joint_edit(2, [](J& r) { r.name[r.name.size() - 1] = 'x'; }), Result::blob_bad_skeleton, sk);
  CHECK_REJECTS(joint_edit(2, [](J& r) { std::snprintf(r.name.data(), r.name.size(), "hip"); }),
                Result::blob_bad_skeleton, sk);
  CHECK_REJECTS(joint_edit(2, [](J& r) { r.rest_offset[1] = kNaN; }), Result::blob_bad_skeleton, sk);
  CHECK_REJECTS(joint_edit(1, [](J& r) { r.has_end_site = 2; }), Result::blob_bad_skeleton, sk);

  const std::uint64_t sens = data_offset(SectionId::kSensorSet);
  const auto sensor_edit = [sens](auto mutate) {
    return verify_edited([&](std::span<std::byte> b) {
      blob::SensorSetRecord r = read_at<blob::SensorSetRecord>(b, sens);
      mutate(r);
      write_at(b, sens, r);
    });
  };
  using S = blob::SensorSetRecord;
  const SectionId ss = SectionId::kSensorSet;
  CHECK_REJECTS(sensor_edit([](S& r) { r.sensors[1].joint = 100; }), Result::blob_bad_count, ss);
  CHECK_REJECTS(sensor_edit([](S& r) { r.sensors[1].joint = -1; }), Result::blob_bad_count, ss);
  CHECK_REJECTS(sensor_edit([](S& r) { r.sensor_count = 7; }), Result::blob_bad_count, ss);
  CHECK_REJECTS(sensor_edit([](S& r) { r.sensor_count = 1; }), Result::blob_bad_count, ss);
  CHECK_REJECTS(sensor_edit([](S& r) { r.weights[0] = -1.0f; }), Result::blob_bad_value, ss);
  CHECK_REJECTS(sensor_edit([](S& r) { r.weights[3] = 0.5f; }), Result::blob_bad_count, ss);
  CHECK_REJECTS(sensor_edit([](S& r) { r.weights[2] = kNaN; }), Result::blob_bad_value, ss);
  CHECK_REJECTS(sensor_edit([](S& r) { r.pelvis_forward_local = {0, 0, 0}; }), Result::blob_bad_value, ss);
  CHECK_REJECTS(sensor_edit([](S& r) { r.sensors[1].name = r.sensors[0].name; }), Result::blob_bad_value, ss);
  CHECK_REJECTS(sensor_edit([](S& r) { r.sensors[4].joint = 1; }), Result::blob_bad_value, ss);

  const std::uint64_t norm = data_offset(SectionId::kNormalisation);
  const int stride = static_cast<int>(info_of(good()).feature_stride);
  const int dim = static_cast<int>(info_of(good()).feature_dimension);
  const auto float_edit = [](std::uint64_t at, float value) {
    return verify_edited([=](std::span<std::byte> b) { write_at(b, at, value); });
  };
  CHECK_REJECTS(float_edit(norm + 4 * 3, kNaN), Result::blob_bad_value, SectionId::kNormalisation);
  CHECK_REJECTS(float_edit(norm + 4 * static_cast<std::uint64_t>(stride + 2), -1.0f), Result::blob_bad_value,
                SectionId::kNormalisation);
  if (stride > dim) {
    CHECK_REJECTS(float_edit(norm + 4 * static_cast<std::uint64_t>(dim), 1.0f), Result::blob_bad_value,
                  SectionId::kNormalisation);
  }
  const std::uint64_t proj = data_offset(SectionId::kProjection);
  CHECK_REJECTS(float_edit(proj + 4 * static_cast<std::uint64_t>(stride), 3.0f), Result::blob_bad_value,
                SectionId::kProjection);
  CHECK_REJECTS(float_edit(proj + 4, std::numeric_limits<float>::infinity()), Result::blob_bad_value,
                SectionId::kProjection);
}

TEST_CASE("kd-tree: out-of-range and cyclic children, overlapping or missing points, bad splits") {
  const blob::DatabaseInfo info = info_of(good());
  const std::uint64_t tree = data_offset(SectionId::kTreeNodes);
  const auto node_at = [tree](std::uint32_t i) { return tree + std::uint64_t{i} * sizeof(blob::TreeNodeRecord); };
  const auto node_of = [&](std::uint32_t i) { return read_at<blob::TreeNodeRecord>(good(), node_at(i)); };
  const auto edit = [&](std::uint32_t i, auto mutate, BlobVerifyLevel level = BlobVerifyLevel::kFull) {
    return verify_edited(
        [&](std::span<std::byte> b) {
          blob::TreeNodeRecord n = read_at<blob::TreeNodeRecord>(b, node_at(i));
          mutate(n);
          write_at(b, node_at(i), n);
        },
        level);
  };
  using N = blob::TreeNodeRecord;
  const SectionId t = SectionId::kTreeNodes;
  REQUIRE(node_of(0).kind == blob::kNodeInner);
  const std::uint32_t right = node_of(0).right_child;
  CHECK_REJECTS(edit(0, [&](N& n) { n.right_child = info.node_count + 5; }), Result::blob_bad_tree, t);
  CHECK_REJECTS(edit(0, [&](N& n) { n.right_child = info.node_count; }), Result::blob_bad_tree, t);
  CHECK_REJECTS(edit(0, [](N& n) { n.right_child = 0; }), Result::blob_bad_tree, t);  // a cycle to itself
  CHECK_REJECTS(edit(0, [](N& n) { n.right_child = 1; }), Result::blob_bad_tree, t);  // both children the same
  CHECK_REJECTS(edit(0, [&](N& n) { n.right_child = right + 1; }), Result::blob_bad_tree, t);
  CHECK_REJECTS(edit(0, [&](N& n) { n.right_child = right - 1; }), Result::blob_bad_tree, t);
  // A child pointing back to an ancestor.
  std::uint32_t inner = 1;
  while (node_of(inner).kind != blob::kNodeInner) ++inner;
  CHECK_REJECTS(edit(inner, [](N& n) { n.right_child = 0; }), Result::blob_bad_tree, t);
  CHECK_REJECTS(edit(0, [](N& n) { n.kind = 7; }), Result::blob_bad_tree, t);
  CHECK_REJECTS(edit(0, [](N& n) { n.kind = blob::kNodeLeaf; }), Result::blob_bad_tree, t);
  CHECK_REJECTS(edit(0, [](N& n) { n.reserved = 1; }), Result::blob_bad_tree, t);
  CHECK_REJECTS(edit(0, [&](N& n) { n.split_dim = info.tree_dimension; }), Result::blob_bad_tree, t);
  CHECK_REJECTS(edit(0, [](N& n) { n.split_low = kNaN; }), Result::blob_bad_tree, t);
  CHECK_REJECTS(edit(0, [](N& n) { n.split_low = n.split_high + 1.0f; }), Result::blob_bad_tree, t);
  CHECK_REJECTS(edit(0, [](N& n) { n.end -= 1; }), Result::blob_bad_tree, t);
  // Leaves overlapping or missing points.
  std::uint32_t leaf = 0;
  while (node_of(leaf).kind != blob::kNodeLeaf) ++leaf;
  std::uint32_t second_leaf = leaf + 1;
  while (node_of(second_leaf).kind != blob::kNodeLeaf) ++second_leaf;
  CHECK_REJECTS(edit(second_leaf, [](N& n) { n.begin -= 1; }), Result::blob_bad_tree, t);
  CHECK_REJECTS(edit(second_leaf, [](N& n) { n.begin += 1; }), Result::blob_bad_tree, t);
  // (This one may be caught first by the split bounds, in REDU: a bad tree either way.)
  CHECK(edit(leaf, [](N& n) { n.end += 1; }).result == Result::blob_bad_tree);
  CHECK_REJECTS(edit(
                    leaf, [](N& n) { n.end += 1; }, BlobVerifyLevel::kStructure),
                Result::blob_bad_tree, t);
  CHECK_REJECTS(edit(info.node_count - 1, [](N& n) { n.end -= 1; }), Result::blob_bad_tree, t);
  CHECK_REJECTS(edit(leaf, [](N& n) { n.end = n.begin; }), Result::blob_bad_tree, t);
  CHECK_REJECTS(edit(leaf, [](N& n) { n.right_child = 3; }), Result::blob_bad_tree, t);
  // Split bounds that lie about the points: found at the full level only (memory safe either way).
  const auto lie = [](N& n) {
    n.split_low = -1e30f;
    n.split_high = -1e30f;
  };
  CHECK_REJECTS(edit(0, lie), Result::blob_bad_tree, SectionId::kReducedPoints);
  CHECK(edit(0, lie, BlobVerifyLevel::kStructure).result == Result::ok);
}

TEST_CASE("permutation, animated joints, clips, calibration pose") {
  const std::uint32_t n = info_of(good()).pose_count;
  const std::uint64_t perm = data_offset(SectionId::kPermutation);
  const std::uint64_t inv = data_offset(SectionId::kInversePermutation);
  const auto u32_edit = [](std::uint64_t at, std::uint32_t value) {
    return verify_edited([=](std::span<std::byte> b) { write_at(b, at, value); });
  };
  const auto u32 = [](std::uint64_t at) { return read_at<std::uint32_t>(good(), at); };
  CHECK_REJECTS(u32_edit(perm + 4, u32(perm)), Result::blob_bad_permutation, SectionId::kInversePermutation);
  CHECK_REJECTS(u32_edit(perm + 20, n), Result::blob_bad_permutation, SectionId::kPermutation);
  CHECK_REJECTS(u32_edit(inv + 8, n + 3), Result::blob_bad_permutation, SectionId::kInversePermutation);
  CHECK_REJECTS(u32_edit(inv, u32(inv + 4)), Result::blob_bad_permutation, SectionId::kInversePermutation);

  const std::uint64_t anim = data_offset(SectionId::kAnimatedJoints);
  const auto anim_edit = [anim](int j, auto mutate) {
    return verify_edited([&](std::span<std::byte> b) {
      const std::uint64_t at = anim + static_cast<std::uint64_t>(j) * sizeof(blob::AnimatedJointRecord);
      blob::AnimatedJointRecord r = read_at<blob::AnimatedJointRecord>(b, at);
      mutate(r);
      write_at(b, at, r);
    });
  };
  using A = blob::AnimatedJointRecord;
  CHECK_REJECTS(anim_edit(1, [](A& r) { r.slot = 3; }), Result::blob_bad_count, SectionId::kAnimatedJoints);
  CHECK_REJECTS(anim_edit(5, [](A& r) { r.slot = 4; }), Result::blob_bad_count, SectionId::kAnimatedJoints);
  CHECK_REJECTS(anim_edit(5,
                          [](A& r) {
                            r.constant_rotation = {2, 0, 0, 0};
                          }),
                Result::blob_bad_value, SectionId::kAnimatedJoints);
  CHECK_REJECTS(anim_edit(5, [](A& r) { r.reserved = 9; }), Result::blob_bad_value, SectionId::kAnimatedJoints);

  const std::uint64_t clips = data_offset(SectionId::kClips);
  const auto clip_edit = [clips](int c, auto mutate) {
    return verify_edited([&](std::span<std::byte> b) {
      const std::uint64_t at = clips + static_cast<std::uint64_t>(c) * sizeof(blob::ClipRecord);
      blob::ClipRecord r = read_at<blob::ClipRecord>(b, at);
      mutate(r);
      write_at(b, at, r);
    });
  };
  using C = blob::ClipRecord;
  const SectionId cs = SectionId::kClips;
  CHECK_REJECTS(clip_edit(1, [](C& r) { r.first_pose += 1; }), Result::blob_bad_clip_table, cs);
  CHECK_REJECTS(clip_edit(2, [](C& r) { r.pose_count += 1; }), Result::blob_bad_clip_table, cs);
  CHECK_REJECTS(clip_edit(2, [](C& r) { r.pose_count -= 1; }), Result::blob_bad_clip_table, cs);
  CHECK_REJECTS(clip_edit(0, [](C& r) { r.pose_count = 0; }), Result::blob_bad_clip_table, cs);
  CHECK_REJECTS(clip_edit(0, [](C& r) { r.pose_count = 0xffffffffu; }), Result::blob_bad_clip_table, cs);
  CHECK_REJECTS(clip_edit(0, [](C& r) { r.rate_hz = 0.0f; }), Result::blob_bad_clip_table, cs);
  CHECK_REJECTS(clip_edit(0, [](C& r) { r.rate_hz = kNaN; }), Result::blob_bad_clip_table, cs);
  CHECK_REJECTS(clip_edit(0, [](C& r) { r.name.fill('z'); }), Result::blob_bad_clip_table, cs);

  const std::uint64_t cali = data_offset(SectionId::kCalibrationPose);
  CHECK_REJECTS(verify_edited([cali](std::span<std::byte> b) { write_at(b, cali + 16, 0.0f); }), Result::blob_bad_value,
                SectionId::kCalibrationPose);
  CHECK_REJECTS(verify_edited([cali](std::span<std::byte> b) { write_at(b, cali + 12, 1.0f); }), Result::blob_bad_value,
                SectionId::kCalibrationPose);
}

TEST_CASE("NaN and infinity in the arrays the search uses; non-unit pose quaternions") {
  const blob::DatabaseInfo info = info_of(good());
  const auto float_edit = [](std::uint64_t at, float value, BlobVerifyLevel level) {
    return verify_edited([=](std::span<std::byte> b) { write_at(b, at, value); }, level);
  };
  const std::uint64_t feat = data_offset(SectionId::kFeatures) + 4 * (info.feature_stride * 17ull + 5);
  const std::uint64_t red = data_offset(SectionId::kReducedPoints) + 4 * (info.reduced_stride * 33ull + 1);
  const std::uint64_t residual =
      data_offset(SectionId::kReducedPoints) + 4 * (info.reduced_stride * 33ull + info.pca_dimension);
  const std::uint64_t pose = data_offset(SectionId::kPoses) + blob::pose_record_size(info.animated_joint_count) * 41ull;
  const float inf = std::numeric_limits<float>::infinity();
  CHECK_REJECTS(float_edit(feat, kNaN, BlobVerifyLevel::kFull), Result::blob_bad_value, SectionId::kFeatures);
  CHECK_REJECTS(float_edit(feat, -inf, BlobVerifyLevel::kFull), Result::blob_bad_value, SectionId::kFeatures);
  if (info.feature_stride > info.feature_dimension) {
    CHECK_REJECTS(
        float_edit(data_offset(SectionId::kFeatures) + 4ull * info.feature_dimension, 1.0f, BlobVerifyLevel::kFull),
        Result::blob_bad_value, SectionId::kFeatures);
  }
  CHECK_REJECTS(float_edit(red, kNaN, BlobVerifyLevel::kFull), Result::blob_bad_value, SectionId::kReducedPoints);
  CHECK_REJECTS(float_edit(residual, -1.0f, BlobVerifyLevel::kFull), Result::blob_bad_value, SectionId::kReducedPoints);
  CHECK_REJECTS(float_edit(pose + 12, 0.5f, BlobVerifyLevel::kFull), Result::blob_bad_value, SectionId::kPoses);
  CHECK_REJECTS(float_edit(pose + 4, inf, BlobVerifyLevel::kFull), Result::blob_bad_value, SectionId::kPoses);
  // The structure level does not scan the bulk arrays: it accepts them, and stays memory safe.
  CHECK(float_edit(feat, kNaN, BlobVerifyLevel::kStructure).result == Result::ok);
  CHECK(float_edit(pose + 12, 0.5f, BlobVerifyLevel::kStructure).result == Result::ok);
}

TEST_CASE("error details format into caller buffers") {
  const Outcome o =
      verify_edited([](std::span<std::byte> b) { b[data_offset(SectionId::kFeatures) + 3] ^= std::byte{1}; },
                    BlobVerifyLevel::kFull, false);
  REQUIRE(o.result == Result::blob_checksum_mismatch);
  char text[256];
  const std::size_t n = format_blob_error(o.detail, text);
  CHECK(n == std::strlen(text));
  CHECK(std::string(text).find("FEAT") != std::string::npos);
  CHECK(std::string(text).find("checksum") != std::string::npos);
  char tiny[8];
  CHECK(format_blob_error(o.detail, tiny) == 7);
  CHECK(std::strlen(tiny) == 7);
  CHECK(format_blob_error(o.detail, std::span<char>()) == 0);
  for (int code = -100; code >= -116; --code) {
    CHECK(std::string(describe(static_cast<Result>(code))) != "unknown result");
  }
}

TEST_CASE("platform: mapping and opening blob files") {
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("sparsecap-test-blob-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const auto write = [&](const std::string& name, std::span<const std::byte> bytes) {
    const std::filesystem::path p = dir / name;
    std::ofstream(p, std::ios::binary)
        .write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
    return p.string();
  };
  const std::string good_path = write("good.blob", good());
  const std::string truncated_path = write("truncated.blob", good().first(good().size() / 2));
  const std::string empty_path = write("empty.blob", {});

  platform::Database db;
  BlobErrorDetail error;
  REQUIRE(db.open(good_path.c_str(), {}, &error) == Result::ok);
  CHECK(db.is_open());
  CHECK(db.view().pose_count() == 600);
  CHECK(reinterpret_cast<std::uintptr_t>(db.view().bytes().data()) % 64 == 0);
  platform::DatabaseOpenOptions structure;
  structure.verify_level = BlobVerifyLevel::kStructure;
  structure.map.populate = true;
  structure.map.advice = platform::MapOptions::Advice::kRandom;
  REQUIRE(db.open(good_path.c_str(), structure, &error) == Result::ok);
  CHECK(db.view().verified_level() == BlobVerifyLevel::kStructure);

  CHECK(db.open(truncated_path.c_str(), {}, &error) == Result::blob_truncated);
  CHECK_FALSE(db.is_open());
  CHECK(db.open(empty_path.c_str(), {}, &error) == Result::blob_truncated);
  CHECK(db.open((dir / "missing.blob").string().c_str(), {}, &error) == Result::io_error);
  CHECK(error.found == ENOENT);
  CHECK(std::string(db.io_error_message()).size() > 0);
  CHECK(db.open(dir.string().c_str(), {}, &error) == Result::io_error);
  CHECK(db.open(nullptr, {}, &error) == Result::invalid_argument);

  platform::MappedFile file;
  REQUIRE(file.open(good_path.c_str()) == Result::ok);
  CHECK(file.bytes().size() == good().size());
  platform::MappedFile moved = std::move(file);
  CHECK_FALSE(file.is_open());
  CHECK(moved.is_open());
  CHECK(std::memcmp(moved.bytes().data(), good().data(), good().size()) == 0);
  moved.close();
  CHECK(moved.bytes().empty());
  std::filesystem::remove_all(dir);
}

TEST_CASE("further calibration poses (CALX): read back, and only in a blob of minor 1 or later") {
  BlobView view;
  REQUIRE(verify_blob(good(), BlobVerifyLevel::kFull, &view) == Result::ok);
  CHECK(read_at<std::uint16_t>(good(), offsetof(blob::FileHeader, format_minor)) == blob::kMinorWithRetargeting);
  REQUIRE(view.calibration_pose_count() == 2);
  Pose first, second, none;
  REQUIRE(view.load_calibration_pose(0, &first) == Result::ok);
  REQUIRE(view.load_calibration_pose(1, &second) == Result::ok);
  CHECK(view.load_calibration_pose(2, &none) == Result::not_found);
  CHECK(view.load_calibration_pose(-1, &none) == Result::not_found);
  CHECK(rotation_angle_between(first.local_rotations[1], second.local_rotations[1]) ==
        doctest::Approx(0.1f).epsilon(1e-3));
  CHECK(rotation_angle_between(first.local_rotations[2], second.local_rotations[2]) < 1e-6f);
  CHECK((second.local_translations[0] - first.local_translations[0]).norm() == 0.0f);

  // The same bytes stamped 1.0: CALX is not a section of that minor.
  using H = blob::FileHeader;
  const Outcome old =
      verify_edited([](std::span<std::byte> b) { write_at<std::uint16_t>(b, offsetof(H, format_minor), 0); });
  CHECK_REJECTS(old, Result::blob_bad_section_table, blob::SectionId::kCalibrationPoses);
  // A count beyond the cap.
  const std::uint64_t count_at =
      test::entry_offset(good(), SectionId::kCalibrationPoses) + offsetof(blob::SectionEntry, element_count);
  const Outcome many = verify_edited([&](std::span<std::byte> b) { write_at<std::uint64_t>(b, count_at, 17); });
  CHECK(many.result != Result::ok);
}

TEST_CASE(
    "the global pose model (GMOD, GPRJ, GPHS, GCOE, GMEA): read back, checked, only in a blob of minor 2 or later") {
  BlobView view;
  REQUIRE(verify_blob(good(), BlobVerifyLevel::kStructure, &view) == Result::ok);
  REQUIRE(view.has_global_model());
  const GlobalModelView& g = view.global_model();
  CHECK(g.record->feature_count == 32);
  CHECK(g.record->input_dimension == static_cast<std::uint32_t>(view.feature_dimension()));
  CHECK(g.record->output_dimension == 3 * g.joints.size());
  CHECK(g.record->candidate_count == 4);
  CHECK(g.record->bandwidth > 0.0f);
  CHECK(g.joints.front().joint >= 1);

  using H = blob::FileHeader;
  const Outcome old =
      verify_edited([](std::span<std::byte> b) { write_at<std::uint16_t>(b, offsetof(H, format_minor), 1); });
  CHECK_REJECTS(old, Result::blob_bad_section_table, SectionId::kGlobalModel);

  // One of the five missing: its id renamed to one this reader does not know (a newer minor's).
  const Outcome missing = verify_edited([](std::span<std::byte> b) {
    write_at<std::uint32_t>(b, entry_offset(b, SectionId::kGlobalMeanPose), blob::fourcc('Z', 'Z', 'Z', 'Z'));
    write_at<std::uint16_t>(b, offsetof(H, format_minor), blob::kFormatMinor + 1);
    const H h = test::header_of(b);
    for (std::uint32_t i = 0; i < h.section_count; ++i) {  // an unknown section must not be required
      write_at<std::uint16_t>(
          b, h.section_table_offset + i * sizeof(blob::SectionEntry) + offsetof(blob::SectionEntry, flags), 0);
    }
  });
  CHECK_REJECTS(missing, Result::blob_missing_section, SectionId::kGlobalMeanPose);

  const std::uint64_t record_at = data_offset(SectionId::kGlobalModel);
  const Outcome features = verify_edited([&](std::span<std::byte> b) {
    write_at<std::uint32_t>(b, record_at + offsetof(blob::GlobalModelRecord, feature_count), 33);
  });
  CHECK_REJECTS(features, Result::blob_bad_count, SectionId::kGlobalProjection);
  const Outcome huge = verify_edited([&](std::span<std::byte> b) {
    write_at<std::uint32_t>(b, record_at + offsetof(blob::GlobalModelRecord, feature_count), 1u << 30);
  });
  CHECK_REJECTS(huge, Result::blob_bad_count, SectionId::kGlobalModel);
  const Outcome outputs = verify_edited([&](std::span<std::byte> b) {
    write_at<std::uint32_t>(b, record_at + offsetof(blob::GlobalModelRecord, output_dimension), 7);
  });
  CHECK_REJECTS(outputs, Result::blob_bad_count, SectionId::kGlobalModel);
  const Outcome bandwidth = verify_edited([&](std::span<std::byte> b) {
    write_at<float>(b, record_at + offsetof(blob::GlobalModelRecord, bandwidth), -1.0f);
  });
  CHECK_REJECTS(bandwidth, Result::blob_bad_value, SectionId::kGlobalModel);
  const Outcome ridge = verify_edited(
      [&](std::span<std::byte> b) { write_at<float>(b, record_at + offsetof(blob::GlobalModelRecord, ridge), kNaN); });
  CHECK_REJECTS(ridge, Result::blob_bad_value, SectionId::kGlobalModel);
  const Outcome reserved = verify_edited([&](std::span<std::byte> b) {
    write_at<std::uint8_t>(b, record_at + offsetof(blob::GlobalModelRecord, reserved) + 5, 1);
  });
  CHECK_REJECTS(reserved, Result::blob_bad_value, SectionId::kGlobalModel);

  // Values: checked at the structure level too (the model is small next to the bulk arrays).
  for (const SectionId id : {SectionId::kGlobalProjection, SectionId::kGlobalPhases, SectionId::kGlobalCoefficients}) {
    const Outcome nan = verify_edited([&](std::span<std::byte> b) { write_at<float>(b, data_offset(id) + 4, kNaN); },
                                      BlobVerifyLevel::kStructure);
    CHECK_REJECTS(nan, Result::blob_bad_value, id);
  }
  // (GPRJ's row padding goes through the same row check as FEAT's and PROJ's, tested above; this
  // blob's D = 24 has none.)
  const std::uint64_t joints_at = data_offset(SectionId::kGlobalMeanPose);
  const Outcome root = verify_edited([&](std::span<std::byte> b) { write_at<std::int16_t>(b, joints_at, 0); });
  CHECK_REJECTS(root, Result::blob_bad_value, SectionId::kGlobalMeanPose);
  const Outcome beyond = verify_edited([&](std::span<std::byte> b) {
    write_at<std::int16_t>(b, joints_at + (g.joints.size() - 1) * sizeof(blob::GlobalModelJointRecord), 1000);
  });
  CHECK_REJECTS(beyond, Result::blob_bad_value, SectionId::kGlobalMeanPose);
  const Outcome unit = verify_edited([&](std::span<std::byte> b) {
    write_at<float>(b, joints_at + offsetof(blob::GlobalModelJointRecord, rotation), 2.0f);
  });
  CHECK_REJECTS(unit, Result::blob_bad_value, SectionId::kGlobalMeanPose);
}

TEST_CASE("the retargeting record (RTGT): read back, every field checked, only in a blob of minor 3 or later") {
  BlobView view;
  REQUIRE(verify_blob(good(), BlobVerifyLevel::kStructure, &view) == Result::ok);
  REQUIRE(view.retargeting().size() == 3);
  CHECK(std::string(view.retargeting()[1].name.data()) == "b.bvh");
  CHECK(view.retargeting()[1].scale == 0.91f);
  CHECK(view.retargeting()[1].folded_root_joints == 2);
  CHECK(view.retargeting()[2].flags == (blob::kRetargetFlagRetargeted | blob::kRetargetFlagThroughMap));

  using H = blob::FileHeader;
  using R = blob::RetargetRecord;
  // RTGT is a section of 1.3: a blob stamped 1.2 must not hold it (GMOD and CALX are older).
  const Outcome old =
      verify_edited([](std::span<std::byte> b) { write_at<std::uint16_t>(b, offsetof(H, format_minor), 2); });
  CHECK_REJECTS(old, Result::blob_bad_section_table, SectionId::kRetargeting);
  // Shapes: the record size, and a count in 1..2^20 (the table stays consistent).
  const std::uint64_t entry = entry_offset(good(), SectionId::kRetargeting);
  const Outcome size = verify_edited([&](std::span<std::byte> b) {
    blob::SectionEntry e = read_at<blob::SectionEntry>(b, entry);
    e.element_size = 48;
    e.element_count *= 2;
    write_at(b, entry, e);
  });
  CHECK_REJECTS(size, Result::blob_bad_count, SectionId::kRetargeting);
  // Values: checked at the structure level (the section is small).
  const std::uint64_t at = data_offset(SectionId::kRetargeting);
  const auto edit = [&](std::size_t record, auto mutate) {
    return verify_edited(
        [&](std::span<std::byte> b) {
          const std::uint64_t offset = at + record * sizeof(R);
          R r = read_at<R>(b, offset);
          mutate(r);
          write_at(b, offset, r);
        },
        BlobVerifyLevel::kStructure);
  };
  CHECK_REJECTS(edit(1, [](R& r) { r.name.fill('x'); }), Result::blob_bad_value, SectionId::kRetargeting);
  CHECK_REJECTS(edit(1, [](R& r) { r.name.fill('\0'); }), Result::blob_bad_value, SectionId::kRetargeting);
  CHECK_REJECTS(edit(1, [](R& r) { r.name[40] = 'x'; }), Result::blob_bad_value, SectionId::kRetargeting);
  CHECK_REJECTS(edit(1, [](R& r) { r.scale = kNaN; }), Result::blob_bad_value, SectionId::kRetargeting);
  CHECK_REJECTS(edit(1, [](R& r) { r.scale = 0.0f; }), Result::blob_bad_value, SectionId::kRetargeting);
  CHECK_REJECTS(edit(1, [](R& r) { r.scale = std::numeric_limits<float>::infinity(); }), Result::blob_bad_value,
                SectionId::kRetargeting);
  CHECK_REJECTS(edit(2, [](R& r) { r.bone_spread = -0.5f; }), Result::blob_bad_value, SectionId::kRetargeting);
  CHECK_REJECTS(edit(2, [](R& r) { r.bone_spread_scaled = kNaN; }), Result::blob_bad_value, SectionId::kRetargeting);
  CHECK_REJECTS(edit(2, [](R& r) { r.flags |= 4; }), Result::blob_bad_value, SectionId::kRetargeting);
  CHECK_REJECTS(edit(2, [](R& r) { r.reserved0 = 1; }), Result::blob_bad_value, SectionId::kRetargeting);
  CHECK_REJECTS(edit(2, [](R& r) { r.reserved[2] = 1; }), Result::blob_bad_value, SectionId::kRetargeting);
  CHECK_REJECTS(edit(2, [](R& r) { r.folded_root_joints = 1000; }), Result::blob_bad_value, SectionId::kRetargeting);
  // A source not retargeted says so: scale 1, no spread, no map, nothing folded.
  CHECK_REJECTS(edit(0, [](R& r) { r.scale = 1.5f; }), Result::blob_bad_value, SectionId::kRetargeting);
  CHECK_REJECTS(edit(0, [](R& r) { r.flags = blob::kRetargetFlagThroughMap; }), Result::blob_bad_value,
                SectionId::kRetargeting);
  CHECK_REJECTS(edit(0, [](R& r) { r.bone_spread = 0.1f; }), Result::blob_bad_value, SectionId::kRetargeting);
  CHECK(edit(1, [](R& r) { r.scale = 2.0f; }).result == Result::ok);
  // The builder refuses what the verifier would.
  tools::SyntheticDatabaseOptions small;
  small.pose_count = 200;
  tools::BlobContents bad = tools::make_synthetic_database(small);
  bad.retargeting = {{"x.bvh", false, false, 0, 0.5f, 0.0f, 0.0f}};
  CHECK_THROWS_AS((void)tools::build_blob(bad), std::invalid_argument);
  bad.retargeting = {{"", true, false, 0, 0.5f, 0.0f, 0.0f}};
  CHECK_THROWS_AS((void)tools::build_blob(bad), std::invalid_argument);
  bad.retargeting = {{"x.bvh", true, false, 0, kNaN, 0.0f, 0.0f}};
  CHECK_THROWS_AS((void)tools::build_blob(bad), std::invalid_argument);
}
