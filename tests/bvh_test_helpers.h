// Comparisons of BVH clips, and a skeleton with the writers' awkward cases, shared by the BVH
// suites.
#pragma once

#include <doctest/doctest.h>

#include <bit>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>

#include "sparsecap/core/skeleton.h"
#include "sparsecap/tools/bvh.h"

namespace sparsecap::test {

/// Joints not in depth-first order (both ends after both arms); an End Site on a leaf
/// (left_end) and one on a joint with a child (right); offsets that are not whole centimetres.
inline Skeleton awkward_bvh_skeleton() {
  Skeleton skeleton;
  REQUIRE(skeleton.add_joint("root", kNoJoint, Vec3(0.013f, 0.97f, -0.0021f)) == Result::ok);
  REQUIRE(skeleton.add_joint("left", 0, Vec3(0.1f, 0, 0.0333f)) == Result::ok);
  REQUIRE(skeleton.add_joint("right", 0, Vec3(-0.1f, 0, 0)) == Result::ok);
  REQUIRE(skeleton.add_joint("left_end", 1, Vec3(0, -0.5f, 0)) == Result::ok);
  REQUIRE(skeleton.add_joint("right_end", 2, Vec3(0, -0.47f, 1e-7f)) == Result::ok);
  REQUIRE(skeleton.set_end_site(3, Vec3(0, -0.07f, 0.01f)) == Result::ok);
  REQUIRE(skeleton.set_end_site(2, Vec3(0.3f, 0, 0)) == Result::ok);
  return skeleton;
}

/// True when both spans hold the same floats bit for bit (so -0 differs from 0).
inline bool bitwise_equal(std::span<const float> a, std::span<const float> b) {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (std::bit_cast<std::uint32_t>(a[i]) != std::bit_cast<std::uint32_t>(b[i])) return false;
  }
  return true;
}

inline bool bitwise_equal(const Vec3& a, const Vec3& b) {
  return bitwise_equal(std::span<const float>(a.data(), 3), std::span<const float>(b.data(), 3));
}

/// "SOURCE:LINE: message" of an error, or "" when there is none (safe in a passing assertion's
/// message, which doctest may evaluate).
inline std::string error_text(const std::optional<tools::TextError>& error, std::string_view source) {
  return error ? error->format(source) : std::string();
}

/// Checks (doctest CHECKs) that two clips hold the same hierarchy and motion, bit for bit.
inline void check_same_clip(const tools::BvhClip& a, const tools::BvhClip& b) {
  REQUIRE(a.joints.size() == b.joints.size());
  for (std::size_t j = 0; j < a.joints.size(); ++j) {
    CAPTURE(j);
    CHECK(a.joints[j].name == b.joints[j].name);
    CHECK(a.joints[j].parent == b.joints[j].parent);
    CHECK(bitwise_equal(a.joints[j].offset, b.joints[j].offset));
    CHECK(a.joints[j].channels == b.joints[j].channels);
    CHECK(a.joints[j].has_end_site == b.joints[j].has_end_site);
    CHECK(bitwise_equal(a.joints[j].end_site_offset, b.joints[j].end_site_offset));
  }
  CHECK(a.frame_count == b.frame_count);
  CHECK(a.frame_time_s == b.frame_time_s);
  CHECK(a.first_file_frame == b.first_file_frame);
  CHECK(bitwise_equal(a.motion, b.motion));
}

}  // namespace sparsecap::test
