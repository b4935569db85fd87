#include "sparsecap/tools/blob_builder.h"

#include "sparsecap/core/sensor_features.h"

#include "sparsecap/tools/nanoflann_points.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <numeric>
#include <stdexcept>
#include <utility>

namespace sparsecap::tools {
namespace {

using blob::SectionId;
using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point start) { return std::chrono::duration<double>(Clock::now() - start).count(); }

[[noreturn]] void bad_input(const std::string& what) { throw std::invalid_argument("blob builder: " + what); }

template <std::size_t N>
void copy_name(std::array<char, N>& field, std::string_view name, const char* what) {
  if (name.size() >= N)
    bad_input(std::string(what) + " '" + std::string(name) + "' longer than " + std::to_string(N - 1) + " bytes");
  field.fill('\0');
  std::copy(name.begin(), name.end(), field.begin());
}

void check_finite(const float* p, std::size_t n, const std::string& what) {
  for (std::size_t i = 0; i < n; ++i) {
    if (!std::isfinite(p[i])) bad_input(what + " holds a non-finite value at index " + std::to_string(i));
  }
}

void check_unit(const Quat& q, const std::string& what) {
  const float n = q.squaredNorm();
  if (!std::isfinite(n) || std::fabs(n - 1.0f) > 1e-2f) bad_input(what + " is not a unit quaternion");
}

// ---- PCA ------------------------------------------------------------------------------------
//
// Everything here is plain double arithmetic in a fixed order (the target is compiled with
// -ffp-contract=off), so a bake gives the same bytes on every IEEE-754 machine: the golden
// blob test rebuilds the golden on x86-64 and on aarch64 and compares bytes. Eigen's
// vectorised kernels (its GEMM and SelfAdjointEigenSolver) fuse multiply-adds on NEON and round
// differently, so they are not used for anything that reaches the blob.

struct Pca {
  int dimension = 0;
  double explained = 0.0;
  double total_variance = 0.0;
  std::vector<double> component_variance;  // descending, all D
  std::vector<float> centre;               // D
  std::vector<float> basis;                // d rows of D, unit, orthogonal
};

/// Eigen-decomposition of a symmetric n x n matrix (row-major, overwritten) by cyclic Jacobi
/// rotations: on return its diagonal holds the eigenvalues and the columns of vectors the unit
/// eigenvectors.
void jacobi_eigen(std::vector<double>& a, std::size_t n, std::vector<double>& vectors) {
  vectors.assign(n * n, 0.0);
  for (std::size_t i = 0; i < n; ++i) vectors[i * n + i] = 1.0;
  const auto at = [&](std::size_t r, std::size_t c) -> double& { return a[r * n + c]; };
  for (int sweep = 0; sweep < 100; ++sweep) {
    double off = 0.0, diagonal = 0.0;
    for (std::size_t p = 0; p < n; ++p) {
      diagonal += at(p, p) * at(p, p);
      for (std::size_t q = p + 1; q < n; ++q) off += at(p, q) * at(p, q);
    }
    if (off <= 1e-30 * diagonal || off == 0.0) return;
    for (std::size_t p = 0; p < n; ++p) {
      for (std::size_t q = p + 1; q < n; ++q) {
        const double apq = at(p, q);
        if (apq == 0.0) continue;
        // t = tan(phi) of the rotation that zeroes a_pq (the smaller root, for stability).
        const double theta = (at(q, q) - at(p, p)) / (2.0 * apq);
        const double t = (theta >= 0.0 ? 1.0 : -1.0) / (std::fabs(theta) + std::sqrt(theta * theta + 1.0));
        const double c = 1.0 / std::sqrt(t * t + 1.0);
        const double s = t * c;
        for (std::size_t k = 0; k < n; ++k) {  // columns p and q
          const double kp = at(k, p), kq = at(k, q);
          at(k, p) = c * kp - s * kq;
          at(k, q) = s * kp + c * kq;
        }
        for (std::size_t k = 0; k < n; ++k) {  // rows p and q
          const double pk = at(p, k), qk = at(q, k);
          at(p, k) = c * pk - s * qk;
          at(q, k) = s * pk + c * qk;
        }
        at(p, q) = 0.0;
        at(q, p) = 0.0;
        for (std::size_t k = 0; k < n; ++k) {
          const double kp = vectors[k * n + p], kq = vectors[k * n + q];
          vectors[k * n + p] = c * kp - s * kq;
          vectors[k * n + q] = s * kp + c * kq;
        }
      }
    }
  }
}

Pca compute_pca(const BlobContents& c, const BlobBuildOptions& o) {
  const std::size_t n = c.pose_count();
  const auto dim = static_cast<std::size_t>(c.feature_dimension());
  const float* x = c.features.data();
  std::vector<double> mean(dim, 0.0);
  for (std::size_t i = 0; i < n; ++i) {
    for (std::size_t j = 0; j < dim; ++j) mean[j] += x[i * dim + j];
  }
  for (double& m : mean) m /= static_cast<double>(n);
  // Covariance, upper triangle accumulated row by row.
  std::vector<double> cov(dim * dim, 0.0);
  std::vector<double> centred(dim);
  for (std::size_t i = 0; i < n; ++i) {
    for (std::size_t j = 0; j < dim; ++j) centred[j] = static_cast<double>(x[i * dim + j]) - mean[j];
    for (std::size_t r = 0; r < dim; ++r) {
      const double v = centred[r];
      double* row = cov.data() + r * dim;
      for (std::size_t q = r; q < dim; ++q) row[q] += v * centred[q];
    }
  }
  Pca pca;
  for (std::size_t r = 0; r < dim; ++r) {
    for (std::size_t q = r; q < dim; ++q) {
      cov[r * dim + q] /= static_cast<double>(n);
      cov[q * dim + r] = cov[r * dim + q];
    }
    pca.total_variance += cov[r * dim + r];
  }
  std::vector<double> vectors;
  jacobi_eigen(cov, dim, vectors);
  // Components by decreasing variance (ties: lower index first).
  std::vector<std::size_t> order(dim);
  std::iota(order.begin(), order.end(), std::size_t{0});
  std::stable_sort(order.begin(), order.end(),
                   [&](std::size_t a, std::size_t b) { return cov[a * dim + a] > cov[b * dim + b]; });
  for (const std::size_t k : order) pca.component_variance.push_back(std::max(0.0, cov[k * dim + k]));

  const int max_d = std::min<int>(static_cast<int>(dim), static_cast<int>(blob::kMaxTreeDimension) - 1);
  int d = o.pca_dimension;
  if (d <= 0) {
    d = 0;
    double kept = 0.0;
    while (d < static_cast<int>(dim) &&
           (pca.total_variance <= 0.0 || kept < o.explained_variance * pca.total_variance)) {
      kept += pca.component_variance[static_cast<std::size_t>(d)];
      ++d;
    }
    d = std::clamp(d, std::max(1, o.min_pca_dimension), std::max(1, o.max_pca_dimension));
    d = std::min(d, max_d);
  }
  if (d < 1 || d > max_d) bad_input("PCA dimension " + std::to_string(d) + " not in 1.." + std::to_string(max_d));
  pca.dimension = d;
  double kept = 0.0;
  for (int i = 0; i < d; ++i) kept += pca.component_variance[static_cast<std::size_t>(i)];
  pca.explained = pca.total_variance > 0.0 ? std::min(1.0, kept / pca.total_variance) : 1.0;

  pca.centre.resize(dim);
  for (std::size_t j = 0; j < dim; ++j) pca.centre[j] = static_cast<float>(mean[j]);
  pca.basis.resize(static_cast<std::size_t>(d) * dim);
  for (int i = 0; i < d; ++i) {
    const std::size_t k = order[static_cast<std::size_t>(i)];
    std::vector<double> v(dim);
    double norm = 0.0;
    for (std::size_t j = 0; j < dim; ++j) {
      v[j] = vectors[j * dim + k];
      norm += v[j] * v[j];
    }
    // Deterministic sign: the largest-magnitude component (first of equals) is positive.
    std::size_t largest = 0;
    for (std::size_t j = 1; j < dim; ++j) {
      if (std::fabs(v[j]) > std::fabs(v[largest])) largest = j;
    }
    const double scale = (v[largest] < 0.0 ? -1.0 : 1.0) / std::sqrt(norm);
    for (std::size_t j = 0; j < dim; ++j)
      pca.basis[static_cast<std::size_t>(i) * dim + j] = static_cast<float>(v[j] * scale);
  }
  return pca;
}

/// Reduced coordinates of every pose (pose order), rows of `stride` floats: the d components
/// <axis_i, f - centre> and the norm of the residual f - centre - sum_i c_i axis_i, computed in
/// double from the float basis and centre the blob stores (the ones the runtime uses), in the
/// same order as KnnSearchJob computes a query's.
std::vector<float> reduce(const BlobContents& c, const Pca& pca, int stride) {
  const std::size_t n = c.pose_count();
  const auto dim = static_cast<std::size_t>(c.feature_dimension());
  const auto d = static_cast<std::size_t>(pca.dimension);
  std::vector<float> out(n * static_cast<std::size_t>(stride), 0.0f);
  std::vector<double> centred(dim), residual(dim);
  for (std::size_t p = 0; p < n; ++p) {
    const float* row = c.features.data() + p * dim;
    float* o = out.data() + p * static_cast<std::size_t>(stride);
    for (std::size_t j = 0; j < dim; ++j) {
      centred[j] = static_cast<double>(row[j]) - static_cast<double>(pca.centre[j]);
      residual[j] = centred[j];
    }
    for (std::size_t i = 0; i < d; ++i) {
      const float* axis = pca.basis.data() + i * dim;
      double x = 0.0;
      for (std::size_t j = 0; j < dim; ++j) x += axis[j] * centred[j];
      for (std::size_t j = 0; j < dim; ++j) residual[j] -= x * axis[j];
      o[i] = static_cast<float>(x);
    }
    double r = 0.0;
    for (std::size_t j = 0; j < dim; ++j) r += residual[j] * residual[j];
    o[d] = static_cast<float>(std::sqrt(r));
  }
  return out;
}

// ---- kd-tree -----------------------------------------------------------------------------------

using ReducedPoints = NanoflannPoints;
using Tree = NanoflannTree;

struct FlatTree {
  std::vector<blob::TreeNodeRecord> nodes;
  std::vector<std::uint32_t> permutation;  // tree position -> pose
  std::uint32_t leaves = 0;
  std::uint32_t depth = 0;
};

// Appends node and its subtree in depth-first pre-order; returns the range it covers.
std::pair<std::uint32_t, std::uint32_t> flatten(const Tree::Node* node, std::uint32_t depth, FlatTree& out) {
  if (depth > blob::kMaxTreeDepth) bad_input("kd-tree deeper than " + std::to_string(blob::kMaxTreeDepth));
  out.depth = std::max(out.depth, depth);
  const std::size_t index = out.nodes.size();
  out.nodes.push_back({});
  if (node->child1 == nullptr && node->child2 == nullptr) {
    blob::TreeNodeRecord& r = out.nodes[index];
    r.kind = blob::kNodeLeaf;
    r.begin = static_cast<std::uint32_t>(node->node_type.lr.left);
    r.end = static_cast<std::uint32_t>(node->node_type.lr.right);
    ++out.leaves;
    return {r.begin, r.end};
  }
  if (node->child1 == nullptr || node->child2 == nullptr) bad_input("kd-tree node with one child");
  const auto left = flatten(node->child1, depth + 1, out);
  const auto right_index = static_cast<std::uint32_t>(out.nodes.size());
  const auto right = flatten(node->child2, depth + 1, out);
  blob::TreeNodeRecord& r = out.nodes[index];
  r.kind = blob::kNodeInner;
  r.split_dim = static_cast<std::uint32_t>(node->node_type.sub.divfeat);
  r.right_child = right_index;
  r.begin = left.first;
  r.end = right.second;
  r.split_low = node->node_type.sub.divlow;
  r.split_high = node->node_type.sub.divhigh;
  return {r.begin, r.end};
}

FlatTree build_tree(const std::vector<float>& reduced, std::size_t count, int stride, int m, int leaf_size) {
  const ReducedPoints points{reduced.data(), count, static_cast<std::size_t>(stride)};
  Tree tree(m, points, nanoflann::KDTreeSingleIndexAdaptorParams(static_cast<std::size_t>(leaf_size)));
  FlatTree flat;
  flat.nodes.reserve(2 * (count / static_cast<std::size_t>(leaf_size) + 1) * 2);
  flatten(tree.root_node, 1, flat);
  flat.permutation.assign(tree.vAcc.begin(), tree.vAcc.end());
  return flat;
}

// ---- writing -----------------------------------------------------------------------------------

struct SectionPlan {
  SectionId id;
  std::uint64_t count;
  std::uint32_t element_size;
  std::uint64_t offset = 0;
};

template <typename T>
void put(std::byte* base, std::uint64_t offset, const T& value) {
  std::memcpy(base + offset, &value, sizeof value);
}

// ---- the phases of build_blob, in order ---------------------------------------------------------

// Sizes, finiteness and unit quaternions of the poses, features and normalisation.
void validate_poses(const BlobContents& c) {
  const std::size_t n = c.pose_count();
  const int joints = c.skeleton.joint_count();
  const int dim = c.feature_dimension();
  if (n == 0) bad_input("no poses");
  if (n > blob::kMaxPoseCount) bad_input("too many poses");
  if (joints == 0) bad_input("empty skeleton");
  if (c.sensor_set.count == 0) bad_input("empty sensor set");
  if (dim <= 0 || dim > kMaxFeatureDimension) bad_input("feature dimension out of range");
  for (int s = 0; s < c.sensor_set.count; ++s) {
    const JointIndex j = c.sensor_set.sensors[static_cast<std::size_t>(s)].joint;
    if (j < 0 || j >= joints) bad_input("sensor joint out of range");
  }
  const auto udim = static_cast<std::size_t>(dim);
  if (c.features.size() != n * udim) bad_input("features must hold pose count x feature dimension numbers");
  if (c.normalisation_mean.size() != udim || c.normalisation_scale.size() != udim) {
    bad_input("normalisation mean and scale must hold feature dimension numbers");
  }
  check_finite(c.features.data(), c.features.size(), "features");
  check_finite(c.normalisation_mean.data(), udim, "normalisation mean");
  check_finite(c.normalisation_scale.data(), udim, "normalisation scale");
  for (std::size_t i = 0; i < udim; ++i) {
    if (c.normalisation_scale[i] < 0.0f) bad_input("negative normalisation scale");
  }
  if (c.rotations.size() != n * static_cast<std::size_t>(joints))
    bad_input("rotations must hold pose count x joint count quaternions");
  for (std::size_t i = 0; i < n; ++i)
    check_finite(c.root_translations[i].data(), 3, "root translation of pose " + std::to_string(i));
  for (std::size_t i = 0; i < c.rotations.size(); ++i) {
    check_finite(c.rotations[i].coeffs().data(), 4, "rotation");
    check_unit(c.rotations[i], "rotation of pose " + std::to_string(i / static_cast<std::size_t>(joints)));
  }
}

// The clips tile the poses; the calibration poses fit the skeleton; the leaf size is in range.
void validate_clips_and_calibration(const BlobContents& c, const BlobBuildOptions& o) {
  const std::size_t n = c.pose_count();
  const int joints = c.skeleton.joint_count();
  if (c.clips.empty()) bad_input("no clips");
  std::uint64_t cursor = 0;
  for (const BlobClip& clip : c.clips) {
    if (clip.first_pose != cursor || clip.pose_count == 0)
      bad_input("clips must tile the poses in order: " + clip.name);
    if (!std::isfinite(clip.rate_hz) || clip.rate_hz <= 0.0f) bad_input("clip rate must be positive: " + clip.name);
    cursor += clip.pose_count;
  }
  if (cursor != n) bad_input("clips cover " + std::to_string(cursor) + " poses, not " + std::to_string(n));
  if (c.calibration_pose && c.calibration_pose->joint_count != joints) bad_input("calibration pose joint count");
  if (!c.more_calibration_poses.empty() && !c.calibration_pose)
    bad_input("further calibration poses without the first");
  if (c.calibration_pose_source > 3 || (c.calibration_pose_source != 0 && !c.calibration_pose))
    bad_input("a calibration pose source out of 0..3 or without the pose");
  if (c.more_calibration_poses.size() > blob::kMaxExtraCalibrationPoses)
    bad_input("more than 16 further calibration poses");
  for (const Pose& p : c.more_calibration_poses) {
    if (p.joint_count != joints) bad_input("calibration pose joint count");
  }
  if (o.leaf_size < 1 || o.leaf_size > static_cast<int>(blob::kMaxLeafSize)) bad_input("leaf size not in 1..256");
}

// The RTGT records: names that fit, finite scales and spreads, consistent flags.
void validate_retargeting(const BlobContents& c) {
  if (c.retargeting.size() > blob::kMaxRetargetSources) bad_input("more than 2^20 retargeted sources");
  for (const BlobRetargetSource& r : c.retargeting) {
    if (r.name.empty()) bad_input("a retargeted source without a name");
    if (!std::isfinite(r.scale) || !(r.scale > 0.0f)) bad_input("retarget scale not finite and positive: " + r.name);
    if (!std::isfinite(r.bone_spread) || !(r.bone_spread >= 0.0f) || !std::isfinite(r.bone_spread_scaled) ||
        !(r.bone_spread_scaled >= 0.0f)) {
      bad_input("bone-length spread not finite and >= 0: " + r.name);
    }
    if (r.folded_root_joints < 0 || r.folded_root_joints > kMaxJoints) bad_input("folded root joints: " + r.name);
    if (!r.retargeted && (r.through_map || r.scale != 1.0f || r.bone_spread != 0.0f || r.bone_spread_scaled != 0.0f ||
                          r.folded_root_joints != 0)) {
      bad_input("a source not retargeted with a scale, spread, map or folded joints: " + r.name);
    }
  }
}

// The global model's sizes, values and joints.
void validate_global_model(const BlobContents& c) {
  if (!c.global_model) return;
  const GlobalModelContents& g = *c.global_model;
  const int joints = c.skeleton.joint_count();
  const auto udim = static_cast<std::size_t>(c.feature_dimension());
  const std::size_t r = g.feature_count();
  if (r == 0 || r > blob::kMaxGlobalFeatures) bad_input("global model random feature count not in 1..8192");
  if (g.projection.size() != r * udim) bad_input("global model projection must hold R x D floats");
  if (g.joints.empty() || g.joints.size() != g.mean_rotations.size())
    bad_input("global model joints and mean rotations differ in count");
  if (g.coefficients.size() != (r + 1) * 3 * g.joints.size())
    bad_input("global model coefficients must hold (R + 1) x 3J floats");
  check_finite(g.projection.data(), g.projection.size(), "global model projection");
  check_finite(g.phases.data(), g.phases.size(), "global model phases");
  check_finite(g.coefficients.data(), g.coefficients.size(), "global model coefficients");
  for (std::size_t i = 0; i < g.joints.size(); ++i) {
    if (g.joints[i] < 1 || g.joints[i] >= joints || (i > 0 && g.joints[i] <= g.joints[i - 1])) {
      bad_input("global model joints must increase within 1..J-1");
    }
    check_unit(g.mean_rotations[i], "global model mean rotation");
  }
}

// ANIM's records, and the joints POSE stores (those whose rotation ever differs from pose 0's
// by more than the tolerance), in slot order.
struct AnimatedJoints {
  std::vector<blob::AnimatedJointRecord> records;
  std::vector<int> joints;
};

AnimatedJoints find_animated_joints(const BlobContents& c, const BlobBuildOptions& o) {
  const std::size_t n = c.pose_count();
  const int joints = c.skeleton.joint_count();
  AnimatedJoints a;
  a.records.resize(static_cast<std::size_t>(joints));
  for (int j = 0; j < joints; ++j) {
    const Quat q0 = c.rotations[static_cast<std::size_t>(j)];
    bool constant = true;
    for (std::size_t i = 1; i < n && constant; ++i) {
      const Quat q =
          same_hemisphere(c.rotations[i * static_cast<std::size_t>(joints) + static_cast<std::size_t>(j)], q0);
      constant = (q.coeffs() - q0.coeffs()).cwiseAbs().maxCoeff() <= o.constant_rotation_tolerance;
    }
    blob::AnimatedJointRecord& r = a.records[static_cast<std::size_t>(j)];
    r.reserved = 0;
    if (constant) {
      const Quat u = q0.normalized();
      r.slot = -1;
      r.constant_rotation = {u.w(), u.x(), u.y(), u.z()};
    } else {
      r.slot = static_cast<std::int16_t>(a.joints.size());
      r.constant_rotation = {1.0f, 0.0f, 0.0f, 0.0f};
      a.joints.push_back(j);
    }
  }
  return a;
}

// Where every section goes: the sections the contents have, in blob::kSectionKinds' order, each
// shaped by blob::section_shape and packed after the table at the section alignment.
struct Layout {
  std::vector<SectionPlan> plan;
  std::uint64_t table_offset = 0;
  std::uint64_t file_size = 0;

  std::uint64_t offset_of(SectionId id) const {
    for (const SectionPlan& p : plan) {
      if (p.id == id) return p.offset;
    }
    throw std::logic_error("blob builder: section not planned");
  }
};

Layout plan_layout(const BlobContents& c, const blob::SectionCounts& counts) {
  Layout layout;
  for (const blob::SectionKind& kind : blob::kSectionKinds) {
    const bool present = kind.id == SectionId::kCalibrationPose                 ? c.calibration_pose.has_value()
                         : kind.id == SectionId::kCalibrationPoses              ? !c.more_calibration_poses.empty()
                         : kind.id == SectionId::kRetargeting                   ? !c.retargeting.empty()
                         : kind.presence == blob::SectionPresence::kGlobalModel ? c.global_model.has_value()
                                                                                : true;
    if (!present) continue;
    const blob::SectionShape shape = blob::section_shape(kind, counts);
    layout.plan.push_back({kind.id, shape.element_count, static_cast<std::uint32_t>(shape.element_size)});
  }
  layout.table_offset = blob::round_up(sizeof(blob::FileHeader), blob::kSectionAlignment);
  std::uint64_t end = layout.table_offset + layout.plan.size() * sizeof(blob::SectionEntry);
  for (SectionPlan& p : layout.plan) {
    p.offset = blob::round_up(end, blob::kSectionAlignment);
    end = p.offset + p.count * p.element_size;
  }
  layout.file_size = blob::round_up(end, blob::kSectionAlignment);
  return layout;
}

// What the sections are written from: the contents and what the earlier phases computed.
struct BlobParts {
  const BlobContents& c;
  const BlobBuildOptions& o;
  const Pca& pca;
  const std::vector<float>& reduced;  // pose order, reduced_stride floats per pose
  const FlatTree& tree;
  const AnimatedJoints& animated;
  const blob::SectionCounts& counts;
};

// Writes each section's bytes at its planned offset.
class SectionWriter {
 public:
  SectionWriter(const BlobParts& parts, const Layout& layout, std::byte* base)
      : p_(parts),
        c_(parts.c),
        layout_(layout),
        base_(base),
        udim_(static_cast<std::size_t>(parts.c.feature_dimension())),
        row_bytes_(static_cast<std::uint32_t>(parts.counts.feature_stride * sizeof(float))) {}

  void write_all() {
    write_info();
    write_skeleton();
    write_sensor_set();
    write_normalisation_and_projection();
    write_tree();
    write_rows();
    write_animated_joints();
    write_poses();
    write_clips();
    write_calibration();
    write_global_model();
    write_retargeting();
  }

 private:
  std::uint64_t offset_of(SectionId id) const { return layout_.offset_of(id); }

  void write_info() {
    const blob::SectionCounts& k = p_.counts;
    blob::DatabaseInfo info{};
    info.pose_count = static_cast<std::uint32_t>(k.pose_count);
    info.joint_count = static_cast<std::uint32_t>(k.joint_count);
    info.animated_joint_count = static_cast<std::uint32_t>(k.animated_joint_count);
    info.clip_count = static_cast<std::uint32_t>(k.clip_count);
    info.feature_dimension = static_cast<std::uint32_t>(udim_);
    info.feature_stride = static_cast<std::uint32_t>(k.feature_stride);
    info.pca_dimension = static_cast<std::uint32_t>(k.pca_dimension);
    info.tree_dimension = static_cast<std::uint32_t>(k.pca_dimension + 1);
    info.reduced_stride = static_cast<std::uint32_t>(k.reduced_stride);
    info.node_count = static_cast<std::uint32_t>(k.node_count);
    info.leaf_count = p_.tree.leaves;
    info.tree_depth = p_.tree.depth;
    info.max_leaf_size = static_cast<std::uint32_t>(p_.o.leaf_size);
    info.flags = c_.calibration_pose ? blob::kInfoFlagHasCalibrationPose |
                                           (c_.calibration_pose_source << blob::kInfoCalibrationSourceShift)
                                     : 0u;
    info.explained_variance = static_cast<float>(p_.pca.explained);
    info.total_variance = static_cast<float>(p_.pca.total_variance);
    for (int i = 0; i < p_.pca.dimension; ++i) {
      info.component_variance[static_cast<std::size_t>(i)] =
          static_cast<float>(p_.pca.component_variance[static_cast<std::size_t>(i)]);
    }
    put(base_, offset_of(SectionId::kInfo), info);
  }

  void write_skeleton() {
    std::uint64_t off = offset_of(SectionId::kSkeleton);
    for (int j = 0; j < c_.skeleton.joint_count(); ++j) {
      const auto ji = static_cast<JointIndex>(j);
      blob::JointRecord r{};
      copy_name(r.name, c_.skeleton.name(ji), "joint name");
      r.parent = c_.skeleton.parent(ji);
      r.has_end_site = c_.skeleton.has_end_site(ji) ? 1 : 0;
      const Vec3& rest = c_.skeleton.rest_offset(ji);
      r.rest_offset = {rest.x(), rest.y(), rest.z()};
      if (r.has_end_site) {
        const Vec3& e = c_.skeleton.end_site_offset(ji);
        r.end_site_offset = {e.x(), e.y(), e.z()};
      }
      check_finite(r.rest_offset.data(), 3, "joint offset");
      check_finite(r.end_site_offset.data(), 3, "end site offset");
      put(base_, off, r);
      off += sizeof r;
    }
  }

  void write_sensor_set() {
    blob::SensorSetRecord s{};
    s.sensor_count = static_cast<std::uint32_t>(c_.sensor_set.count);
    s.feature_dimension = static_cast<std::uint32_t>(udim_);
    for (std::size_t t = 0; t < s.weights.size(); ++t) s.weights[t] = c_.sensor_set.weights.c[t];
    const Vec3& f = c_.sensor_set.pelvis_forward_local;
    s.pelvis_forward_local = {f.x(), f.y(), f.z()};
    for (int i = 0; i < c_.sensor_set.count; ++i) {
      const SensorSlot& slot = c_.sensor_set.sensors[static_cast<std::size_t>(i)];
      copy_name(s.sensors[static_cast<std::size_t>(i)].name, slot.name_view(), "sensor name");
      s.sensors[static_cast<std::size_t>(i)].joint = slot.joint;
    }
    put(base_, offset_of(SectionId::kSensorSet), s);
  }

  void write_normalisation_and_projection() {
    std::uint64_t off = offset_of(SectionId::kNormalisation);
    std::memcpy(base_ + off, c_.normalisation_mean.data(), udim_ * sizeof(float));
    std::memcpy(base_ + off + row_bytes_, c_.normalisation_scale.data(), udim_ * sizeof(float));
    off = offset_of(SectionId::kProjection);
    std::memcpy(base_ + off, p_.pca.centre.data(), udim_ * sizeof(float));
    for (int i = 0; i < p_.pca.dimension; ++i) {
      std::memcpy(base_ + off + (static_cast<std::uint64_t>(i) + 1) * row_bytes_,
                  p_.pca.basis.data() + static_cast<std::size_t>(i) * udim_, udim_ * sizeof(float));
    }
  }

  void write_tree() {
    const std::size_t n = c_.pose_count();
    std::memcpy(base_ + offset_of(SectionId::kTreeNodes), p_.tree.nodes.data(),
                p_.tree.nodes.size() * sizeof(blob::TreeNodeRecord));
    std::memcpy(base_ + offset_of(SectionId::kPermutation), p_.tree.permutation.data(), n * sizeof(std::uint32_t));
    std::vector<std::uint32_t> inverse(n);
    for (std::size_t t = 0; t < n; ++t) inverse[p_.tree.permutation[t]] = static_cast<std::uint32_t>(t);
    std::memcpy(base_ + offset_of(SectionId::kInversePermutation), inverse.data(), n * sizeof(std::uint32_t));
  }

  // FEATURES and REDUCED_POINTS in tree order.
  void write_rows() {
    const std::uint64_t feat = offset_of(SectionId::kFeatures);
    const std::uint64_t red = offset_of(SectionId::kReducedPoints);
    const std::size_t reduced_stride = p_.counts.reduced_stride;
    const std::uint64_t reduced_row = reduced_stride * sizeof(float);
    for (std::size_t t = 0; t < c_.pose_count(); ++t) {
      const std::size_t pose = p_.tree.permutation[t];
      std::memcpy(base_ + feat + t * row_bytes_, c_.features.data() + pose * udim_, udim_ * sizeof(float));
      std::memcpy(base_ + red + t * reduced_row, p_.reduced.data() + pose * reduced_stride, reduced_row);
    }
  }

  void write_animated_joints() {
    std::uint64_t off = offset_of(SectionId::kAnimatedJoints);
    for (const blob::AnimatedJointRecord& r : p_.animated.records) {
      put(base_, off, r);
      off += sizeof r;
    }
  }

  void write_poses() {
    const std::uint64_t off = offset_of(SectionId::kPoses);
    const auto joints = static_cast<std::size_t>(c_.skeleton.joint_count());
    const std::vector<int>& animated_joints = p_.animated.joints;
    const std::uint32_t record = blob::pose_record_size(static_cast<std::uint32_t>(animated_joints.size()));
    std::vector<float> buffer(record / sizeof(float));
    for (std::size_t i = 0; i < c_.pose_count(); ++i) {
      const Vec3& t = c_.root_translations[i];
      buffer[0] = t.x();
      buffer[1] = t.y();
      buffer[2] = t.z();
      for (std::size_t s = 0; s < animated_joints.size(); ++s) {
        const Quat q = c_.rotations[i * joints + static_cast<std::size_t>(animated_joints[s])].normalized();
        buffer[3 + 4 * s] = q.w();
        buffer[4 + 4 * s] = q.x();
        buffer[5 + 4 * s] = q.y();
        buffer[6 + 4 * s] = q.z();
      }
      std::memcpy(base_ + off + i * record, buffer.data(), record);
    }
  }

  void write_clips() {
    std::uint64_t off = offset_of(SectionId::kClips);
    for (const BlobClip& clip : c_.clips) {
      blob::ClipRecord r{};
      copy_name(r.name, clip.name, "clip name");
      r.first_pose = clip.first_pose;
      r.pose_count = clip.pose_count;
      r.rate_hz = clip.rate_hz;
      r.source_frame_offset = clip.source_frame_offset;
      r.flags = clip.flags;
      put(base_, off, r);
      off += sizeof r;
    }
  }

  void write_calibration_record(const Pose& pose, std::byte* destination) const {
    const int joints = c_.skeleton.joint_count();
    std::vector<float> buffer(blob::calibration_record_size(static_cast<std::uint32_t>(joints)) / sizeof(float), 0.0f);
    const Vec3& t = pose.local_translations[0];
    check_finite(t.data(), 3, "calibration root translation");
    buffer[0] = t.x();
    buffer[1] = t.y();
    buffer[2] = t.z();
    for (int j = 0; j < joints; ++j) {
      check_unit(pose.local_rotations[static_cast<std::size_t>(j)], "calibration rotation");
      const Quat q = pose.local_rotations[static_cast<std::size_t>(j)].normalized();
      const auto k = static_cast<std::size_t>(4 + 4 * j);
      buffer[k] = q.w();
      buffer[k + 1] = q.x();
      buffer[k + 2] = q.y();
      buffer[k + 3] = q.z();
    }
    std::memcpy(destination, buffer.data(), buffer.size() * sizeof(float));
  }

  void write_calibration() {
    if (c_.calibration_pose)
      write_calibration_record(*c_.calibration_pose, base_ + offset_of(SectionId::kCalibrationPose));
    const std::uint32_t record = blob::calibration_record_size(static_cast<std::uint32_t>(c_.skeleton.joint_count()));
    for (std::size_t i = 0; i < c_.more_calibration_poses.size(); ++i) {
      write_calibration_record(c_.more_calibration_poses[i],
                               base_ + offset_of(SectionId::kCalibrationPoses) + i * record);
    }
  }

  void write_global_model() {
    if (!c_.global_model) return;
    const GlobalModelContents& g = *c_.global_model;
    const std::size_t r = g.feature_count();
    blob::GlobalModelRecord record = g.record;
    record.feature_count = static_cast<std::uint32_t>(r);
    record.input_dimension = static_cast<std::uint32_t>(udim_);
    record.output_joint_count = static_cast<std::uint32_t>(g.joints.size());
    record.output_dimension = static_cast<std::uint32_t>(3 * g.joints.size());
    record.reserved = {};
    put(base_, offset_of(SectionId::kGlobalModel), record);
    std::byte* projection = base_ + offset_of(SectionId::kGlobalProjection);
    for (std::size_t i = 0; i < r; ++i) {
      std::memcpy(projection + i * row_bytes_, g.projection.data() + i * udim_, udim_ * sizeof(float));
    }
    std::memcpy(base_ + offset_of(SectionId::kGlobalPhases), g.phases.data(), r * sizeof(float));
    std::memcpy(base_ + offset_of(SectionId::kGlobalCoefficients), g.coefficients.data(),
                g.coefficients.size() * sizeof(float));
    std::uint64_t off = offset_of(SectionId::kGlobalMeanPose);
    for (std::size_t i = 0; i < g.joints.size(); ++i) {
      const Quat q = g.mean_rotations[i].normalized();
      blob::GlobalModelJointRecord jr{};
      jr.joint = static_cast<std::int16_t>(g.joints[i]);
      jr.rotation = {q.w(), q.x(), q.y(), q.z()};
      put(base_, off, jr);
      off += sizeof jr;
    }
  }

  void write_retargeting() {
    if (c_.retargeting.empty()) return;
    std::uint64_t off = offset_of(SectionId::kRetargeting);
    for (const BlobRetargetSource& source : c_.retargeting) {
      blob::RetargetRecord r{};
      copy_name(r.name, source.name, "retargeted source name");
      r.scale = source.scale;
      r.bone_spread = source.bone_spread;
      r.bone_spread_scaled = source.bone_spread_scaled;
      r.flags = (source.retargeted ? blob::kRetargetFlagRetargeted : 0u) |
                (source.through_map ? blob::kRetargetFlagThroughMap : 0u);
      r.folded_root_joints = static_cast<std::uint16_t>(source.folded_root_joints);
      put(base_, off, r);
      off += sizeof r;
    }
  }

  const BlobParts& p_;
  const BlobContents& c_;
  const Layout& layout_;
  std::byte* base_;
  std::size_t udim_;
  std::uint32_t row_bytes_;
};

// The section table (flags from blob::kSectionKinds, checksums of the written sections), then
// the header and its checksum.
void write_table_and_header(const BlobContents& c, const Layout& layout, std::byte* base) {
  for (std::size_t i = 0; i < layout.plan.size(); ++i) {
    const SectionPlan& p = layout.plan[i];
    blob::SectionEntry e{};
    e.id = static_cast<std::uint32_t>(p.id);
    e.version = 1;
    e.flags = blob::section_kind(e.id)->required_flag ? blob::kSectionFlagRequired : std::uint16_t{0};
    e.offset = p.offset;
    e.size = p.count * p.element_size;
    e.element_count = p.count;
    e.element_size = p.element_size;
    e.checksum = blob::blob_hash64({base + p.offset, static_cast<std::size_t>(e.size)});
    put(base, layout.table_offset + i * sizeof(blob::SectionEntry), e);
  }
  blob::FileHeader h{};
  h.magic = blob::kMagic;
  h.format_major = blob::kFormatMajor;
  // The lowest minor that describes this blob, so that older readers keep reading what they can.
  h.format_minor = !c.retargeting.empty() || c.calibration_pose_source != 0 ? blob::kMinorWithRetargeting
                   : c.global_model                                         ? blob::kMinorWithGlobalModel
                   : c.more_calibration_poses.empty()                       ? std::uint16_t{0}
                                                                            : blob::kMinorWithCalibrationPoses;
  h.endian_marker = blob::kEndianMarker;
  h.size_of_float = sizeof(float);
  h.size_of_index = sizeof(std::uint32_t);
  h.size_of_header = sizeof(blob::FileHeader);
  h.size_of_section_entry = sizeof(blob::SectionEntry);
  h.section_alignment = blob::kSectionAlignment;
  h.file_size = layout.file_size;
  h.section_table_offset = layout.table_offset;
  h.section_count = static_cast<std::uint32_t>(layout.plan.size());
  h.source_hash = c.source_hash;
  h.section_table_checksum =
      blob::blob_hash64({base + layout.table_offset, layout.plan.size() * sizeof(blob::SectionEntry)});
  put(base, 0, h);
  h.header_checksum = blob::blob_hash64({base, offsetof(blob::FileHeader, header_checksum)});
  put(base, 0, h);
}

}  // namespace

void BlobContents::append_pose(const Pose& pose, std::span<const float> standardised_features) {
  const int joints = skeleton.joint_count();
  if (pose.joint_count != joints) bad_input("append_pose: pose joint count differs from the skeleton's");
  if (standardised_features.size() != static_cast<std::size_t>(feature_dimension())) {
    bad_input("append_pose: feature vector length differs from the sensor set's feature dimension");
  }
  root_translations.push_back(pose.local_translations[0]);
  for (int j = 0; j < joints; ++j) rotations.push_back(pose.local_rotations[static_cast<std::size_t>(j)]);
  features.insert(features.end(), standardised_features.begin(), standardised_features.end());
}

void BlobContents::standardise_features(std::span<const float> raw) {
  const std::size_t d = normalisation_mean.size();
  const std::size_t n = d > 0 ? raw.size() / d : 0;
  features.resize(n * d);
  for (std::size_t i = 0; i < n; ++i) {
    for (std::size_t k = 0; k < d; ++k) {
      features[i * d + k] = (raw[i * d + k] - normalisation_mean[k]) * normalisation_scale[k];
    }
  }
}

FeatureMoments feature_moments(std::span<const float> raw, std::size_t dimension) {
  const std::size_t d = dimension;
  const std::size_t n = d > 0 ? raw.size() / d : 0;
  FeatureMoments m{std::vector<double>(d, 0.0), std::vector<double>(d, 0.0)};
  for (std::size_t i = 0; i < n; ++i) {
    for (std::size_t k = 0; k < d; ++k) m.mean[k] += raw[i * d + k];
  }
  for (double& v : m.mean) v /= static_cast<double>(n);
  for (std::size_t i = 0; i < n; ++i) {
    for (std::size_t k = 0; k < d; ++k) {
      const double dev = raw[i * d + k] - m.mean[k];
      m.variance[k] += dev * dev;
    }
  }
  for (double& v : m.variance) v /= static_cast<double>(n);
  return m;
}

BlobBytes build_blob(const BlobContents& c, const BlobBuildOptions& o, BlobBuildReport* out_report) {
  // ---- validate the contents
  validate_poses(c);
  validate_clips_and_calibration(c, o);
  validate_global_model(c);
  validate_retargeting(c);
  const std::size_t n = c.pose_count();
  const auto udim = static_cast<std::size_t>(c.feature_dimension());

  // ---- PCA and reduced points
  auto start = Clock::now();
  const Pca pca = compute_pca(c, o);
  const int m = pca.dimension + 1;
  const auto stride = static_cast<std::uint32_t>(blob::round_up(udim, blob::kFeatureStrideMultiple));
  const auto reduced_stride =
      static_cast<std::uint32_t>(blob::round_up(static_cast<std::uint64_t>(m), blob::kReducedStrideMultiple));
  const std::vector<float> reduced = reduce(c, pca, static_cast<int>(reduced_stride));
  const double seconds_pca = seconds_since(start);

  // ---- kd-tree
  start = Clock::now();
  const FlatTree tree = build_tree(reduced, n, static_cast<int>(reduced_stride), m, o.leaf_size);
  const double seconds_tree = seconds_since(start);

  // ---- animated joints
  start = Clock::now();
  const AnimatedJoints animated = find_animated_joints(c, o);
  const auto animated_count = static_cast<std::uint32_t>(animated.joints.size());

  // ---- layout: every section's shape from blob::kSectionKinds
  blob::SectionCounts counts;
  counts.joint_count = static_cast<std::uint64_t>(c.skeleton.joint_count());
  counts.pose_count = n;
  counts.animated_joint_count = animated_count;
  counts.clip_count = c.clips.size();
  counts.feature_stride = stride;
  counts.pca_dimension = static_cast<std::uint64_t>(pca.dimension);
  counts.reduced_stride = reduced_stride;
  counts.node_count = tree.nodes.size();
  if (c.global_model) {
    counts.global_feature_count = c.global_model->feature_count();
    counts.global_output_joint_count = c.global_model->joints.size();
    counts.global_output_dimension = 3 * c.global_model->joints.size();
  }
  counts.listed_count = c.more_calibration_poses.size();
  counts.listed_source_count = c.retargeting.size();
  const Layout layout = plan_layout(c, counts);
  BlobBytes bytes(static_cast<std::size_t>(layout.file_size), std::byte{0});

  // ---- sections, then the section table, checksums and header
  const BlobParts parts{c, o, pca, reduced, tree, animated, counts};
  SectionWriter(parts, layout, bytes.data()).write_all();
  write_table_and_header(c, layout, bytes.data());
  const double seconds_write = seconds_since(start);

  if (out_report != nullptr) {
    BlobBuildReport& r = *out_report;
    r.pca_dimension = pca.dimension;
    r.explained_variance = pca.explained;
    r.node_count = static_cast<std::uint32_t>(tree.nodes.size());
    r.leaf_count = tree.leaves;
    r.tree_depth = tree.depth;
    r.animated_joint_count = static_cast<int>(animated_count);
    r.file_size = layout.file_size;
    r.bytes_per_pose = static_cast<double>(layout.file_size) / static_cast<double>(n);
    r.pose_record_bytes = blob::pose_record_size(animated_count);
    r.seconds_pca = seconds_pca;
    r.seconds_tree = seconds_tree;
    r.seconds_write = seconds_write;
  }
  return bytes;
}

void write_blob_file(const std::string& path, std::span<const std::byte> bytes) {
  const std::string temporary = path + ".tmp";
  {
    std::ofstream out(temporary, std::ios::binary | std::ios::trunc);
    if (!out) throw std::runtime_error("cannot create " + temporary);
    out.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
    out.close();
    if (!out) throw std::runtime_error("cannot write " + temporary);
  }
  if (std::rename(temporary.c_str(), path.c_str()) != 0) {
    std::remove(temporary.c_str());
    throw std::runtime_error("cannot rename " + temporary + " to " + path);
  }
}

void SourceHasher::add(std::string_view name, std::span<const std::byte> bytes) {
  stream_.update(std::as_bytes(std::span<const char>(name.data(), name.size())));
  const std::byte zero{0};
  stream_.update({&zero, 1});
  std::array<std::byte, 8> size{};
  std::uint64_t s = bytes.size();
  for (auto& b : size) {
    b = static_cast<std::byte>(s & 0xffu);
    s >>= 8;
  }
  stream_.update(size);
  stream_.update(bytes);
}

}  // namespace sparsecap::tools
