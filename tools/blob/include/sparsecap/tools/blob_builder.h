// The host-side blob builder (docs/blob-format.md): takes a motion database in memory, computes
// the PCA the kd-tree splits on, builds the tree with nanoflann, flattens it into index-addressed
// records and writes the 64-byte aligned, checksummed sections. Allocates freely and reports bad
// input with exceptions (std::invalid_argument, std::runtime_error for I/O).
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "sparsecap/core/blob_format.h"
#include "sparsecap/core/math.h"
#include "sparsecap/core/pose.h"
#include "sparsecap/core/sensor_set.h"
#include "sparsecap/core/skeleton.h"

namespace sparsecap::tools {

/// std::allocator with 64-byte alignment, so a built blob can be verified in memory.
template <typename T>
struct Aligned64Allocator {
  using value_type = T;
  Aligned64Allocator() = default;
  template <typename U>
  Aligned64Allocator(const Aligned64Allocator<U>&) noexcept {}
  T* allocate(std::size_t n) {
    return static_cast<T*>(::operator new (n * sizeof(T), std::align_val_t{blob::kSectionAlignment}));
  }
  void deallocate(T* p, std::size_t) noexcept { ::operator delete (p, std::align_val_t{blob::kSectionAlignment}); }
  template <typename U>
  bool operator==(const Aligned64Allocator<U>&) const noexcept {
    return true;
  }
};

/// Bytes of a blob, 64-byte aligned in memory.
using BlobBytes = std::vector<std::byte, Aligned64Allocator<std::byte>>;

/// One clip of the database: poses [first_pose, first_pose + pose_count).
struct BlobClip {
  std::string name;  ///< source name (at most 63 bytes), e.g. "cmu-daz/014/14_04.bvh"
  std::uint32_t first_pose = 0;
  std::uint32_t pose_count = 0;
  float rate_hz = 60.0f;                  ///< rate of the poses in the database
  std::uint32_t source_frame_offset = 0;  ///< source file frame of the clip's first pose
  std::uint32_t flags = 0;                ///< free for the bake (e.g. mirrored); not interpreted
};

/// How the bake retargeted one source clip (an RTGT record, format 1.3; docs/retargeting.md).
struct BlobRetargetSource {
  std::string name;  ///< source name, 1..63 bytes
  bool retargeted = false;
  bool through_map = false;  ///< only when retargeted
  int folded_root_joints = 0;
  float scale = 1.0f;  ///< 1 when not retargeted
  float bone_spread = 0.0f, bone_spread_scaled = 0.0f;
};

/// The global pose model (GMOD ... GMEA, format 1.2) in memory; see blob::GlobalModelRecord for
/// how the runtime evaluates it.
struct GlobalModelContents {
  /// Hyper-parameters and validation figures; the builder fills the counts and dimensions.
  blob::GlobalModelRecord record{};
  /// R x D frequencies, row-major, D = the feature dimension (unpadded).
  std::vector<float> projection;
  /// R phases.
  std::vector<float> phases;
  /// (R + 1) x 3J coefficients, row-major; the last row is the intercept.
  std::vector<float> coefficients;
  /// The J output joints (increasing, none the root) and their mean local rotations.
  std::vector<JointIndex> joints;
  std::vector<Quat> mean_rotations;

  std::size_t feature_count() const { return phases.size(); }
};

/// Everything a blob holds, in memory, poses in database order (clip after clip).
struct BlobContents {
  Skeleton skeleton;
  SensorSet sensor_set;
  /// Standardisation of the raw features: standardised[i] = (raw[i] - mean[i]) * scale[i];
  /// feature_dimension() numbers each.
  std::vector<float> normalisation_mean;
  std::vector<float> normalisation_scale;
  /// N x D standardised weighted feature vectors, row-major, D = sensor_set.feature_dimension().
  std::vector<float> features;
  /// Per pose: the root joint's translation (world frame, metres).
  std::vector<Vec3> root_translations;
  /// N x J local joint rotations, pose-major (pose i, joint j at i * J + j).
  std::vector<Quat> rotations;
  std::vector<BlobClip> clips;
  /// The database's T-pose reference, if any (only its rotations and root translation are kept).
  std::optional<Pose> calibration_pose;
  /// Where calibration_pose came from (INFO flags bits 1-2, docs/blob-format.md): 0 a clip's
  /// T-pose frame (and every blob that does not say), 1 a given frame, 2 the skeleton's rest
  /// pose, 3 synthesised. Must be 0 without calibration_pose.
  std::uint32_t calibration_pose_source = 0;
  /// Further calibration T-poses (CALX, format 1.1; at most blob::kMaxExtraCalibrationPoses;
  /// needs calibration_pose). Empty: the blob is written as format 1.0.
  std::vector<Pose> more_calibration_poses;
  /// Per source clip, how it was retargeted (RTGT, format 1.3); empty: no RTGT section.
  std::vector<BlobRetargetSource> retargeting;
  /// The global pose model (format 1.2); absent: no GMOD ... GMEA sections.
  std::optional<GlobalModelContents> global_model;
  /// Hash of the sources the contents were made from (SourceHasher).
  std::uint64_t source_hash = 0;

  std::size_t pose_count() const { return root_translations.size(); }
  int feature_dimension() const { return sensor_set.feature_dimension(); }
  /// Appends one pose (root translation and every joint's rotation) and its feature vector.
  void append_pose(const Pose& pose, std::span<const float> standardised_features);
  /// features = the rows of raw (N x D, row-major) standardised with normalisation_mean and
  /// normalisation_scale (D numbers each, D = their size).
  void standardise_features(std::span<const float> raw);
};

/// Per-dimension mean and variance (divided by N) of raw feature vectors, in double: what a
/// bake standardises its features with.
struct FeatureMoments {
  std::vector<double> mean;
  std::vector<double> variance;
};
/// The moments of N = raw.size() / dimension rows of `dimension` numbers (row-major), summed
/// row by row in order. N must be at least 1.
FeatureMoments feature_moments(std::span<const float> raw, std::size_t dimension);

struct BlobBuildOptions {
  /// The PCA keeps the fewest components whose variance reaches this fraction of the total...
  double explained_variance = 0.95;
  /// ...but at least this many...
  int min_pca_dimension = 4;
  /// ...and at most this many. Fewer split coordinates make the kd-tree much more effective
  /// (measured: synthetic 1M poses, d = 9 against 13; real cmu-daz, d = 9..12 against 15) while
  /// the residual-norm coordinate keeps the lower bound useful; d + 1 <= 31 is the hard limit.
  int max_pca_dimension = 10;
  /// > 0: keep exactly this many components, ignoring the three rules above.
  int pca_dimension = 0;
  /// Most points per kd-tree leaf (nanoflann's leaf_max_size), 1..256.
  int leaf_size = 16;
  /// A joint whose rotation never differs from pose 0's by more than this (per quaternion
  /// component, after sign alignment) is stored once in ANIM instead of in every pose.
  float constant_rotation_tolerance = 0.0f;
};

/// What the builder chose and measured.
struct BlobBuildReport {
  int pca_dimension = 0;
  double explained_variance = 0.0;
  std::uint32_t node_count = 0;
  std::uint32_t leaf_count = 0;
  std::uint32_t tree_depth = 0;
  int animated_joint_count = 0;
  std::uint64_t file_size = 0;
  double bytes_per_pose = 0.0;   ///< file size / pose count
  double pose_record_bytes = 0;  ///< bytes of one POSE record
  double seconds_pca = 0.0;
  double seconds_tree = 0.0;
  double seconds_write = 0.0;
};

/// Builds the blob. Throws std::invalid_argument naming the first inconsistency of contents
/// (sizes, non-finite values, non-unit quaternions, clips not tiling the poses, ...), or a tree
/// deeper than blob::kMaxTreeDepth.
BlobBytes build_blob(const BlobContents& contents, const BlobBuildOptions& options = {},
                     BlobBuildReport* out_report = nullptr);

/// Writes bytes to path atomically (temporary file, then rename); std::runtime_error on failure.
void write_blob_file(const std::string& path, std::span<const std::byte> bytes);

/// The suggested source hash (docs/blob-format.md): XXH64 over, for each source in database
/// order, its name, a zero byte, its size as 8 little-endian bytes and its bytes.
class SourceHasher {
 public:
  void add(std::string_view name, std::span<const std::byte> bytes);
  std::uint64_t digest() const { return stream_.digest(); }

 private:
  blob::Hash64Stream stream_{0};
};

}  // namespace sparsecap::tools
