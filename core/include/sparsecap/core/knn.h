// k-nearest-neighbour search on a verified blob (docs/blob-format.md, "Search"), as jobs:
// caller-owned query and result spans, validate() then run(), no heap allocation, fixed-size
// stacks bounded by blob::kMaxTreeDepth.
// Each run() uses about 16 KB of stack (the depth-first stack is sized for kMaxTreeDepth).
//
// Distances are squared Euclidean distances between standardised weighted feature vectors
// (the metric of paper eq. 2). The kd-tree splits on the reduced coordinates of the blob (the
// PCA components plus the norm of the residual), whose distance is a lower bound of the full
// distance; the search prunes with that bound and ranks candidates by the full distance.
// Results are ordered by (distance, pose index), so ties are broken the same way everywhere:
// the exact search and the brute-force search return identical neighbours and distances.
#pragma once

#include <cstdint>
#include <limits>
#include <span>

#include "sparsecap/core/blob.h"
#include "sparsecap/core/limits.h"
#include "sparsecap/core/result.h"

namespace sparsecap {

/// Pose index of an unused result slot.
inline constexpr std::uint32_t kNoPose = 0xffffffffu;

/// One neighbour: a pose index of the blob and its squared feature distance to the query.
struct Neighbour {
  std::uint32_t pose = kNoPose;
  float distance_sq = std::numeric_limits<float>::infinity();
};

/// Work done by one search, for benchmarks and tuning.
struct KnnStats {
  std::uint32_t nodes_visited = 0;
  std::uint32_t leaves_visited = 0;
  std::uint32_t points_bounded = 0;  ///< reduced-space lower bounds computed
  std::uint32_t full_distances = 0;  ///< full-dimension distances computed (started)
};

/// Squared distance between two feature rows of `stride` floats (zero padded), accumulated in
/// a fixed order; once a partial sum exceeds `limit` it returns that partial sum (> limit).
/// The kd-tree search and the brute-force search both use it, so their distances are
/// bit-identical.
float feature_distance_sq(const float* a, const float* b, int stride,
                          float limit = std::numeric_limits<float>::infinity());

/// k nearest neighbours of a query with the blob's kd-tree: exact by default, approximate when
/// epsilon > 0 or max_leaves > 0.
struct KnnSearchJob {
  const BlobView* blob = nullptr;
  /// Standardised weighted feature vector (BlobView::standardise), feature_dimension() numbers.
  /// A query holding NaN matches nothing (out_count 0); the search stays well defined.
  std::span<const float> query;
  /// Neighbours wanted, 1..kMaxNeighbours.
  int k = 8;
  /// Approximation bound, >= 0: a subtree or point is skipped when its lower bound times
  /// (1 + epsilon)^2 exceeds the current k-th distance. With max_leaves == 0 each returned
  /// distance is then at most (1 + epsilon)^2 times the true one of the same rank. 0: exact.
  float epsilon = 0.0f;
  /// 0: depth-first search, exact (for epsilon 0). > 0: best-first (priority) search that stops
  /// after this many leaves: approximate, without a distance guarantee, but with a bounded
  /// worst-case time; its recall is measured by the benchmark (sparsecap-blob-bench).
  std::uint32_t max_leaves = 0;
  /// Output, at least k elements: the neighbours, nearest first; slots past the pose count are
  /// {kNoPose, infinity}.
  std::span<Neighbour> out_neighbours;
  /// Optional: receives min(k, pose count).
  int* out_count = nullptr;
  /// Optional: receives the work counters.
  KnnStats* out_stats = nullptr;

  /// True when the blob is valid, the query holds at least feature_dimension() numbers,
  /// 1 <= k <= kMaxNeighbours, out_neighbours holds k elements and epsilon >= 0.
  bool validate() const;
  /// Runs the search; invalid_argument when validate() is false. Never allocates.
  Result run() const;
};

/// Squared distance between two feature rows over the listed dimensions only: the squared
/// differences summed in the listed order with one accumulator (no early exit). The masked
/// BruteForceKnnJob ranks with it, and a caller that scores further poses on the same
/// dimensions (the reconstructor's training set) uses it so their distances agree bit for bit.
float masked_feature_distance_sq(const float* a, const float* b, std::span<const std::uint16_t> dimensions);

/// k nearest neighbours by scanning every feature row: the reference for tests and benchmarks,
/// and with a mask the exact search over a subset of the feature dimensions (the reconstructor's
/// search while a sensor is lost: the kd-tree's bound holds for the full metric only).
struct BruteForceKnnJob {
  const BlobView* blob = nullptr;
  std::span<const float> query;
  int k = 8;
  std::span<Neighbour> out_neighbours;
  int* out_count = nullptr;
  /// Optional mask: the feature dimensions the distance sums, strictly increasing, each below
  /// feature_dimension(). Empty: every dimension (feature_distance_sq). Non-empty: the distance is
  /// masked_feature_distance_sq, and the query's numbers outside the mask are never read.
  std::span<const std::uint16_t> dimensions;

  /// As KnnSearchJob::validate (without epsilon), and the mask as documented above.
  bool validate() const;
  /// Fills out_neighbours, ordered by (distance, pose index) like every search here;
  /// invalid_argument when validate() is false. Never allocates.
  Result run() const;
};

}  // namespace sparsecap
