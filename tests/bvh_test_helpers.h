// Comparisons of BVH clips shared by the BVH suites.
#pragma once

#include <doctest/doctest.h>

#include <bit>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>

#include "sparsecap/tools/bvh.h"

namespace sparsecap::test {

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
