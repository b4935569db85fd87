// kd-tree search on the mapped blob (docs/blob-format.md, "Search").
//
// The tree lives in the reduced space R^m, m = d + 1: a point's coordinates are its d PCA
// components and the norm of its residual (the part of the feature vector the d components
// miss). For an orthonormal projection P and any two feature vectors q, p:
//   |q - p|^2 = |P^T (q - p)|^2 + |r_q - r_p|^2 >= |P^T q - P^T p|^2 + (|r_q| - |r_p|)^2,
// so the reduced distance is a lower bound of the full distance, and so is the distance from
// the reduced query to a node's region. The search descends depth first (nearer child first),
// prunes a subtree or a point when its bound exceeds the current k-th full distance (widened a
// little so float rounding can never prune a true neighbour), and computes the full distance,
// with early exit, only for points that survive.
#include <algorithm>
#include <cmath>

#include "sparsecap/core/knn.h"

namespace sparsecap {
namespace {

constexpr float kInfinity = std::numeric_limits<float>::infinity();

/// Fixed-capacity result list, sorted by (distance, pose).
class ResultSet {
 public:
  explicit ResultSet(int k) : k_(k) {}

  /// The k-th distance, or infinity while fewer than k are held.
  float worst() const { return count_ < k_ ? kInfinity : distance_[k_ - 1]; }
  int count() const { return count_; }

  /// Inserts (distance, pose) when it precedes the current k-th entry.
  bool offer(float distance, std::uint32_t pose) {
    if (count_ == k_) {
      const float w = distance_[k_ - 1];
      if (distance > w || (distance == w && pose >= pose_[k_ - 1])) return false;
    }
    int i = count_ < k_ ? count_++ : k_ - 1;
    while (i > 0 && (distance_[i - 1] > distance || (distance_[i - 1] == distance && pose_[i - 1] > pose))) {
      distance_[i] = distance_[i - 1];
      pose_[i] = pose_[i - 1];
      --i;
    }
    distance_[i] = distance;
    pose_[i] = pose;
    return true;
  }

  void write(std::span<Neighbour> out, int k, int* out_count) const {
    for (int i = 0; i < k; ++i) {
      const auto s = static_cast<std::size_t>(i);
      out[s] = i < count_ ? Neighbour{pose_[s], distance_[s]} : Neighbour{};
    }
    if (out_count != nullptr) *out_count = count_;
  }

 private:
  int k_;
  int count_ = 0;
  std::array<float, kMaxNeighbours> distance_{};
  std::array<std::uint32_t, kMaxNeighbours> pose_{};
};

/// Sum of squared differences of two reduced rows (stride a multiple of 4).
inline float reduced_distance_sq(const float* a, const float* b, int stride) {
  float acc[4] = {0.0f, 0.0f, 0.0f, 0.0f};
  for (int i = 0; i < stride; i += 4) {
    for (int j = 0; j < 4; ++j) {
      const float d = a[i + j] - b[i + j];
      acc[j] += d * d;
    }
  }
  return (acc[0] + acc[2]) + (acc[1] + acc[3]);
}

/// Asks for the cache lines of [begin, end) at once, so their misses overlap.
inline void prefetch_rows(const float* begin, const float* end) {
  const auto* p = static_cast<const char*>(static_cast<const void*>(begin));
  const auto* e = static_cast<const char*>(static_cast<const void*>(end));
  for (; p < e; p += 64) __builtin_prefetch(p);
}

/// Copies the query into a zero-padded row of the blob's feature stride.
void pad_query(const BlobView& blob, std::span<const float> query, float* out) {
  const int dim = blob.feature_dimension(), stride = blob.feature_stride();
  for (int i = 0; i < stride; ++i) out[i] = i < dim ? query[static_cast<std::size_t>(i)] : 0.0f;
}

bool valid_common(const BlobView* blob, std::span<const float> query, int k, std::span<Neighbour> out) {
  return blob != nullptr && blob->valid() && query.size() >= static_cast<std::size_t>(blob->feature_dimension()) &&
         k >= 1 && k <= kMaxNeighbours && out.size() >= static_cast<std::size_t>(k);
}

}  // namespace

float feature_distance_sq(const float* a, const float* b, int stride, float limit) {
  // Eight lanes, blocks of eight floats; the lane sums are combined in one fixed order both for
  // the early-exit check (every 16 floats) and for the result. Partial sums only grow, so a
  // partial sum above limit proves the full one is too.
  float acc[8] = {0.0f, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f};
  const auto total = [&acc] {
    return ((acc[0] + acc[4]) + (acc[2] + acc[6])) + ((acc[1] + acc[5]) + (acc[3] + acc[7]));
  };
  int i = 0;
  for (; i + 16 <= stride; i += 16) {
    for (int j = 0; j < 8; ++j) {
      const float d0 = a[i + j] - b[i + j];
      acc[j] += d0 * d0;
    }
    for (int j = 0; j < 8; ++j) {
      const float d1 = a[i + 8 + j] - b[i + 8 + j];
      acc[j] += d1 * d1;
    }
    if (i + 16 < stride) {
      const float partial = total();
      if (partial > limit) return partial;
    }
  }
  for (; i < stride; i += 8) {
    for (int j = 0; j < 8; ++j) {
      const float d = a[i + j] - b[i + j];
      acc[j] += d * d;
    }
  }
  return total();
}

bool KnnSearchJob::validate() const {
  return valid_common(blob, query, k, out_neighbours) && epsilon >= 0.0f && std::isfinite(epsilon);
}

namespace {

/// The query in both spaces, and the pruning rule shared by both traversals.
struct PreparedQuery {
  alignas(64) std::array<float, blob::kMaxFeatureStride> full;
  alignas(64) std::array<float, blob::kMaxTreeDimension> reduced;
  double tau = 0.0;     // absolute widening of the bound, see update_limit
  double shrink = 1.0;  // 1 / (1 + epsilon)
};

void prepare(const BlobView& b, std::span<const float> query, float epsilon, PreparedQuery& p) {
  const int dim = b.feature_dimension();
  const int d = b.pca_dimension();
  pad_query(b, query, p.full.data());
  p.reduced.fill(0.0f);
  // Reduced query, in double: components x_i = <axis_i, q - centre>, and the residual norm.
  std::array<double, blob::kMaxFeatureStride> centred;
  const float* centre = b.projection_centre();
  for (int i = 0; i < dim; ++i) {
    centred[static_cast<std::size_t>(i)] = double{p.full[static_cast<std::size_t>(i)]} - centre[i];
  }
  std::array<double, blob::kMaxFeatureStride> residual = centred;
  double reduced_norm_sq = 0.0;
  for (int c = 0; c < d; ++c) {
    const float* axis = b.projection_axis(c);
    double x = 0.0;
    for (int i = 0; i < dim; ++i) x += axis[i] * centred[static_cast<std::size_t>(i)];
    for (int i = 0; i < dim; ++i) residual[static_cast<std::size_t>(i)] -= x * axis[i];
    p.reduced[static_cast<std::size_t>(c)] = static_cast<float>(x);
    reduced_norm_sq += x * x;
  }
  double residual_sq = 0.0;
  for (int i = 0; i < dim; ++i)
    residual_sq += residual[static_cast<std::size_t>(i)] * residual[static_cast<std::size_t>(i)];
  p.reduced[static_cast<std::size_t>(d)] = static_cast<float>(std::sqrt(residual_sq));
  p.tau = 1e-6 * (1.0 + std::sqrt(reduced_norm_sq + residual_sq));
  p.shrink = 1.0 / (1.0 + static_cast<double>(epsilon));
}

/// Results plus the pruning limit derived from the current k-th distance w: a bound B is
/// pruned when B > limit, with
///   limit = ((sqrt(w) * (1 + 1e-4) + tau) / (1 + epsilon))^2,   tau = 1e-6 * (1 + |query|).
/// The widening covers the rounding of the stored float coordinates and of the float sums
/// (relative errors ~1e-6), so for epsilon = 0 a pruned point's full distance is certainly
/// above w and the search returns exactly what the brute force returns.
class Candidates {
 public:
  Candidates(int k, const PreparedQuery& q) : results_(k), q_(q) {}

  float worst() const { return results_.worst(); }
  double limit() const { return limit_; }
  float limit_f() const { return limit_f_; }
  const ResultSet& results() const { return results_; }

  /// Scans the tree positions [begin, end) of a leaf.
  void scan_leaf(const BlobView& b, const blob::TreeNodeRecord& leaf, std::span<const std::uint32_t> permutation,
                 KnnStats& stats) {
    const int reduced_stride = b.reduced_stride();
    const int stride = b.feature_stride();
    prefetch_rows(b.reduced_row(leaf.begin), b.reduced_row(leaf.end));
    for (std::uint32_t t = leaf.begin; t < leaf.end; ++t) {
      ++stats.points_bounded;
      const float bound = reduced_distance_sq(q_.reduced.data(), b.reduced_row(t), reduced_stride);
      if (bound > limit_f_) continue;
      ++stats.full_distances;
      const float w = results_.worst();
      const float dist = feature_distance_sq(q_.full.data(), b.feature_row(t), stride, w);
      if (dist <= w && results_.offer(dist, permutation[t])) update_limit();
    }
  }

 private:
  void update_limit() {
    const float w = results_.worst();
    if (w == kInfinity) return;
    const double r = (std::sqrt(static_cast<double>(w)) * (1.0 + 1e-4) + q_.tau) * q_.shrink;
    limit_ = r * r;
    limit_f_ = static_cast<float>(limit_);
  }

  ResultSet results_;
  const PreparedQuery& q_;
  double limit_ = kInfinity;
  float limit_f_ = kInfinity;
};

/// The two children of inner node `node` (record `n`) seen from the query's coordinate `v` on the
/// split dimension: the nearer one, the farther one, and the squared distance from `v` to the
/// farther one's side of the split. Real is the traversal's precision.
template <typename Real>
struct SplitSides {
  std::uint32_t near_child;
  std::uint32_t far_child;
  Real cut;
};

template <typename Real>
SplitSides<Real> split_sides(std::uint32_t node, const blob::TreeNodeRecord& n, Real v) {
  const Real diff_low = v - n.split_low;
  const Real diff_high = v - n.split_high;
  if (diff_low + diff_high < Real(0)) return {node + 1, n.right_child, diff_high * diff_high};
  return {n.right_child, node + 1, diff_low * diff_low};
}

/// Depth-first traversal, nearer child first, with an explicit stack. An entry either visits a
/// node (setting dists[dim] = value first, for a far child) or restores dists[dim] after a far
/// child's subtree; dists[i] is the squared distance from the query to the current cell along
/// coordinate i, and their sum the cell's lower bound (nanoflann's incremental distance). At
/// most two entries per inner ancestor are on the stack, so 2 * kMaxTreeDepth suffice.
void depth_first(const BlobView& b, const PreparedQuery& q, Candidates& candidates, KnnStats& stats) {
  struct Entry {
    std::uint32_t node;  // kRestore for a restore entry
    std::int32_t dim;
    double value;
    double mindist;
  };
  constexpr std::uint32_t kRestore = 0xffffffffu;
  constexpr std::size_t kStackSize = 2 * blob::kMaxTreeDepth + 2;
  std::array<Entry, kStackSize> stack;
  std::size_t top = 0;
  std::array<double, blob::kMaxTreeDimension> dists{};
  const std::span<const blob::TreeNodeRecord> nodes = b.tree_nodes();
  const std::span<const std::uint32_t> permutation = b.permutation();
  std::uint32_t node = 0;
  double mindist = 0.0;
  for (;;) {
    // Descend from `node` (not pruned) to a leaf, deferring far children.
    for (;;) {
      ++stats.nodes_visited;
      const blob::TreeNodeRecord& n = nodes[node];
      if (n.kind == blob::kNodeLeaf) break;
      const auto s = static_cast<std::size_t>(n.split_dim);
      const SplitSides<double> sides = split_sides(node, n, static_cast<double>(q.reduced[s]));
      const double far_mindist = mindist - dists[s] + sides.cut;
      if (far_mindist <= candidates.limit() && top + 2 <= kStackSize) {
        stack[top++] = {kRestore, static_cast<std::int32_t>(s), dists[s], 0.0};
        stack[top++] = {sides.far_child, static_cast<std::int32_t>(s), sides.cut, far_mindist};
      }
      node = sides.near_child;
    }
    ++stats.leaves_visited;
    candidates.scan_leaf(b, nodes[node], permutation, stats);
    // Next deferred subtree that survives the current limit.
    bool found = false;
    while (top > 0) {
      const Entry e = stack[--top];
      if (e.node == kRestore) {
        dists[static_cast<std::size_t>(e.dim)] = e.value;
        continue;
      }
      if (e.mindist > candidates.limit()) continue;  // its restore entry below resets dists
      dists[static_cast<std::size_t>(e.dim)] = e.value;
      node = e.node;
      mindist = e.mindist;
      found = true;
      break;
    }
    if (!found) return;
  }
}

/// Best-first (priority) traversal with a leaf budget, FLANN style: a min-heap of deferred
/// branches keyed by an estimate of their cell distance (the parent's estimate plus the squared
/// distance to the split); each pop descends greedily to a leaf, deferring the far children.
/// The heap has a fixed capacity; when it is full the farther half is dropped (those branches
/// are the last the budget would reach).
void best_first(const BlobView& b, const PreparedQuery& q, std::uint32_t max_leaves, Candidates& candidates,
                KnnStats& stats) {
  struct Branch {
    float mindist;
    std::uint32_t node;
  };
  constexpr std::size_t kHeapCapacity = 1024;
  std::array<Branch, kHeapCapacity> heap;
  std::size_t size = 0;
  const auto farther = [](const Branch& x, const Branch& y) { return x.mindist > y.mindist; };
  const auto push = [&](Branch branch) {
    if (size == kHeapCapacity) {
      std::nth_element(heap.begin(), heap.begin() + kHeapCapacity / 2, heap.begin() + size,
                       [](const Branch& x, const Branch& y) { return x.mindist < y.mindist; });
      size = kHeapCapacity / 2;
      std::make_heap(heap.begin(), heap.begin() + size, farther);
    }
    heap[size++] = branch;
    std::push_heap(heap.begin(), heap.begin() + size, farther);
  };
  const std::span<const blob::TreeNodeRecord> nodes = b.tree_nodes();
  const std::span<const std::uint32_t> permutation = b.permutation();
  // Descends from the nearest deferred branch to a leaf; kNone when no branch is left.
  constexpr std::uint32_t kNone = 0xffffffffu;
  const auto next_leaf = [&]() -> std::uint32_t {
    if (size == 0) return kNone;
    std::pop_heap(heap.begin(), heap.begin() + size, farther);
    const Branch branch = heap[--size];
    if (branch.mindist > candidates.limit_f()) {  // every other branch is farther still
      size = 0;
      return kNone;
    }
    std::uint32_t node = branch.node;
    const float mindist = branch.mindist;
    for (;;) {
      ++stats.nodes_visited;
      const blob::TreeNodeRecord& n = nodes[node];
      if (n.kind == blob::kNodeLeaf) return node;
      const SplitSides<float> sides = split_sides(node, n, q.reduced[n.split_dim]);
      const float far_mindist = mindist + sides.cut;
      if (far_mindist <= candidates.limit_f()) push({far_mindist, sides.far_child});
      node = sides.near_child;
    }
  };
  // One leaf of lookahead: the next leaf's rows are requested from memory while the current
  // one is scanned, so their cache misses overlap.
  push({0.0f, 0});
  std::uint32_t current = next_leaf();
  while (current != kNone) {
    const std::uint32_t following = next_leaf();
    if (following != kNone) {
      prefetch_rows(b.reduced_row(nodes[following].begin), b.reduced_row(nodes[following].end));
    }
    ++stats.leaves_visited;
    candidates.scan_leaf(b, nodes[current], permutation, stats);
    if (stats.leaves_visited >= max_leaves) break;
    current = following;
  }
}

}  // namespace

Result KnnSearchJob::run() const {
  if (!validate()) return Result::invalid_argument;
  PreparedQuery q;
  prepare(*blob, query, epsilon, q);
  Candidates candidates(k, q);
  KnnStats stats;
  if (max_leaves == 0) {
    depth_first(*blob, q, candidates, stats);
  } else {
    best_first(*blob, q, max_leaves, candidates, stats);
  }
  candidates.results().write(out_neighbours, k, out_count);
  if (out_stats != nullptr) *out_stats = stats;
  return Result::ok;
}

float masked_feature_distance_sq(const float* a, const float* b, std::span<const std::uint16_t> dimensions) {
  float sum = 0.0f;
  for (const std::uint16_t d : dimensions) {
    const float diff = a[d] - b[d];
    sum += diff * diff;
  }
  return sum;
}

bool BruteForceKnnJob::validate() const {
  if (!valid_common(blob, query, k, out_neighbours)) return false;
  const auto dim = static_cast<std::uint32_t>(blob->feature_dimension());
  std::uint32_t next = 0;  // the lowest index the next mask entry may take
  for (const std::uint16_t d : dimensions) {
    if (d < next || d >= dim) return false;
    next = std::uint32_t{d} + 1;
  }
  return true;
}

Result BruteForceKnnJob::run() const {
  if (!validate()) return Result::invalid_argument;
  const BlobView& b = *blob;
  const std::span<const std::uint32_t> permutation = b.permutation();
  ResultSet results(k);
  const std::uint32_t n = b.pose_count();
  if (!dimensions.empty()) {
    for (std::uint32_t t = 0; t < n; ++t) {
      const float dist = masked_feature_distance_sq(b.feature_row(t), query.data(), dimensions);
      if (dist <= results.worst()) (void)results.offer(dist, permutation[t]);
    }
    results.write(out_neighbours, k, out_count);
    return Result::ok;
  }
  alignas(64) std::array<float, blob::kMaxFeatureStride> q;
  pad_query(b, query, q.data());
  const int stride = b.feature_stride();
  for (std::uint32_t t = 0; t < n; ++t) {
    const float worst = results.worst();
    const float dist = feature_distance_sq(q.data(), b.feature_row(t), stride, worst);
    if (dist <= worst) (void)results.offer(dist, permutation[t]);
  }
  results.write(out_neighbours, k, out_count);
  return Result::ok;
}

}  // namespace sparsecap
