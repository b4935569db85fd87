// libFuzzer target of the blob verifier (docs/blob-format.md). Each input is verified twice at
// both levels: as given (which mostly exercises the header, table and checksum checks), and
// with every computable checksum refreshed (so mutations reach the deeper checks of counts,
// tree, permutation, values). Inputs are copied into a 64-byte aligned buffer first, as a
// mapping would be. Whatever verifies must then be usable without a fault: queries of both
// kinds, brute force, poses, clips, the retargeting records.
//   build-fuzz/tests/fuzz_blob_verifier -max_total_time=60 build-fuzz/blob-work tests/fuzz/corpus/blob
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <cstring>

#include "blob_test_support.h"
#include "sparsecap/core/blob.h"
#include "sparsecap/core/knn.h"

namespace {

using namespace sparsecap;

void exercise(const BlobView& v, const std::uint8_t* data, std::size_t size) {
  std::array<float, blob::kMaxFeatureStride> query{};
  for (int i = 0; i < v.feature_dimension(); ++i) {
    query[static_cast<std::size_t>(i)] =
        size > 0 ? static_cast<float>(data[static_cast<std::size_t>(i) % size]) / 64.0f - 2.0f : 0.0f;
  }
  const std::span<const float> q(query.data(), static_cast<std::size_t>(v.feature_dimension()));
  std::array<Neighbour, kMaxNeighbours> out;
  for (const std::uint32_t budget : {0u, 4u}) {
    const int k = 1 + static_cast<int>(size % kMaxNeighbours);
    int count = -1;
    if (test::tree_neighbours(v, q, std::span(out).first(static_cast<std::size_t>(k)), budget, 0.0f, nullptr, &count) !=
        Result::ok)
      std::abort();
    const int expected = std::min<long long>(k, v.pose_count());
    if (count != expected) std::abort();
    for (int i = 0; i < count; ++i) {
      if (out[static_cast<std::size_t>(i)].pose >= v.pose_count()) std::abort();
    }
  }
  if (test::brute_force_neighbours(v, q, std::span(out).first(3)) != Result::ok) std::abort();
  Pose pose;
  const std::uint32_t last = v.pose_count() - 1;
  if (v.load_pose(0, &pose) != Result::ok || v.load_pose(last, &pose) != Result::ok) std::abort();
  if (v.has_calibration_pose() && v.load_calibration_pose(&pose) != Result::ok) std::abort();
  Skeleton skeleton;
  (void)v.load_skeleton(&skeleton);
  SensorSet sensors;
  (void)v.load_sensor_set(&sensors);
  std::uint32_t next = 0;
  (void)v.pose_in_same_clip(last, -1, &next);
  if (v.clip_of_pose(last) < 0) std::abort();
  // RTGT as inspect prints it: every record verified, so names end and scales are usable.
  for (const blob::RetargetRecord& r : v.retargeting()) {
    if (std::memchr(r.name.data(), '\0', r.name.size()) == nullptr || !(r.scale > 0.0f) || !(r.bone_spread >= 0.0f))
      std::abort();
  }
}

void verify_all_levels(std::span<const std::byte> bytes, const std::uint8_t* data, std::size_t size) {
  for (const BlobVerifyLevel level : {BlobVerifyLevel::kStructure, BlobVerifyLevel::kFull}) {
    BlobView view;
    BlobErrorDetail error;
    const Result r = verify_blob(bytes, level, &view, &error);
    char text[256];
    (void)format_blob_error(error, text);
    if (succeeded(r) != view.valid()) std::abort();
    if (succeeded(r)) exercise(view, data, size);
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::span<const std::byte> input(reinterpret_cast<const std::byte*>(data), size);
  {
    test::AlignedBlob copy(input);
    verify_all_levels(copy.cbytes(), data, size);
  }
  {
    test::AlignedBlob copy(input);
    test::refresh_checksums(copy.bytes());
    verify_all_levels(copy.cbytes(), data, size);
  }
  return 0;
}
