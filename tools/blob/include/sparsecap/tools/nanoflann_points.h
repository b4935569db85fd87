// The one nanoflann adaptor of the project: row-major float points (count rows, stride floats
// apart, the first dim of each indexed), as nanoflann's dataset interface wants them. The blob
// builder's kd-tree over the reduced points and the checks and benchmarks that compare the
// exact kNN with nanoflann on the full-dimension features all use it. Host-side; needs
// nanoflann::nanoflann on the include path.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include <nanoflann.hpp>

namespace sparsecap::tools {

struct NanoflannPoints {
  const float* data = nullptr;
  std::size_t count = 0;
  std::size_t stride = 0;  ///< floats from one point to the next

  /// Points of dim floats each, packed in features (features.size() / dim of them).
  static NanoflannPoints packed(const std::vector<float>& features, std::size_t dim) {
    return {features.data(), dim == 0 ? 0 : features.size() / dim, dim};
  }

  std::size_t kdtree_get_point_count() const { return count; }
  float kdtree_get_pt(std::size_t i, std::size_t d) const { return data[i * stride + d]; }
  /// No precomputed bounding box: nanoflann computes it.
  template <typename Box>
  bool kdtree_get_bbox(Box&) const {
    return false;
  }
};

/// A kd-tree over NanoflannPoints, L2 (squared) distances, the dimension given at run time,
/// 32-bit point indices.
using NanoflannTree = nanoflann::KDTreeSingleIndexAdaptor<nanoflann::L2_Simple_Adaptor<float, NanoflannPoints>,
                                                          NanoflannPoints, -1, std::uint32_t>;

}  // namespace sparsecap::tools
