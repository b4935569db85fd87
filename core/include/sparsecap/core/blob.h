// Access to a motion database blob (docs/blob-format.md) held in memory the caller owns,
// typically a read-only memory mapping (platform/database.h).
//
// FlatBuffers-verifier style: verify_blob() checks the whole buffer before anything reads it,
// with overflow-safe range checks, alignment checks and one choke point for failures, and only
// then hands out a BlobView. A bad blob is an error Result with a detail record, never an
// assert, a crash or an exception. Nothing here allocates, and the large arrays are used in
// place.
#pragma once

#include <cstddef>
#include <cstdint>
#include <span>

#include "sparsecap/core/blob_format.h"
#include "sparsecap/core/math.h"
#include "sparsecap/core/pose.h"
#include "sparsecap/core/result.h"
#include "sparsecap/core/sensor_set.h"
#include "sparsecap/core/skeleton.h"

namespace sparsecap {

/// How much of a blob verify_blob() reads.
enum class BlobVerifyLevel : std::uint8_t {
  /// Every check except those that read the three bulk arrays (FEAT, REDU, POSE) element by
  /// element: header, section table, offsets, sizes, alignment, counts, the checksums of every
  /// other section, skeleton, sensor set, normalisation, projection, tree structure,
  /// permutation and clip table. Afterwards every index the runtime follows is in range (memory
  /// safe), but the bulk values are unchecked. For blobs already verified in full once (at
  /// install time, by `sparsecap-tool inspect`), when open-to-ready time matters.
  kStructure,
  /// Everything: also the bulk arrays' checksums, no NaN or infinity in FEAT and REDU, zero
  /// padding lanes, unit quaternions in POSE, and every kd-tree split bound against its points.
  kFull,
};

/// What verify_blob() rejected and where. `what` is a static string naming the failed check.
struct BlobErrorDetail {
  Result code = Result::ok;
  std::uint32_t section = 0;   ///< fourcc of the section, 0 for the header / table / file
  std::uint64_t offset = 0;    ///< byte offset in the blob of the offending item
  std::uint64_t expected = 0;  ///< what the check wanted (a size, a count, a checksum, ...)
  std::uint64_t found = 0;     ///< what the blob holds
  const char* what = "";       ///< never null
};

/// Writes a one-line English description of detail into out, zero-terminated and truncated to
/// fit, e.g. "blob checksum mismatch in section FEAT at offset 19008: section checksum
/// (expected 1827... / 0xfda9..., found 1314... / 0xb66b...)". Returns the number of characters
/// written without the zero (0 when out is empty). Does not allocate.
std::size_t format_blob_error(const BlobErrorDetail& detail, std::span<char> out);

class BlobView;

/// The global pose model of a blob (GMOD and its arrays, docs/blob-format.md); `record` is null
/// when the blob has none.
struct GlobalModelView {
  const blob::GlobalModelRecord* record = nullptr;
  const float* projection = nullptr;    ///< feature_count rows of feature_stride floats
  const float* phases = nullptr;        ///< feature_count floats
  const float* coefficients = nullptr;  ///< feature_count + 1 rows of output_dimension floats
  std::span<const blob::GlobalModelJointRecord> joints;
};

namespace detail {
/// Where each part of a verified blob lives; filled by verify_blob() only.
struct BlobLayout {
  const std::byte* base = nullptr;
  std::size_t size = 0;
  BlobVerifyLevel level = BlobVerifyLevel::kFull;
  const blob::FileHeader* header = nullptr;
  std::span<const blob::SectionEntry> sections;
  int unknown_sections = 0;
  const blob::DatabaseInfo* info = nullptr;
  std::span<const blob::JointRecord> joints;
  const blob::SensorSetRecord* sensor_set = nullptr;
  const float* normalisation = nullptr;
  const float* projection = nullptr;
  const float* features = nullptr;
  const float* reduced = nullptr;
  std::span<const blob::TreeNodeRecord> nodes;
  std::span<const std::uint32_t> permutation;
  std::span<const std::uint32_t> inverse_permutation;
  std::span<const blob::AnimatedJointRecord> animated;
  const std::byte* poses = nullptr;
  std::span<const blob::ClipRecord> clips;
  const std::byte* calibration = nullptr;
  const std::byte* more_calibration = nullptr;
  std::uint32_t more_calibration_count = 0;
  GlobalModelView global_model{};
  std::span<const blob::RetargetRecord> retargeting;
};
}  // namespace detail

/// Verifies bytes as a blob of this reader's format major version at the given level. On
/// success *out_view refers to bytes (which must outlive it and stay unchanged) and the
/// result is ok; on failure *out_view is reset, *out_error (when given) says what and where,
/// and the result is one of the blob_* errors of result.h, or invalid_argument for a null
/// out_view. bytes.data() must be 64-byte aligned (blob_misaligned otherwise).
Result verify_blob(std::span<const std::byte> bytes, BlobVerifyLevel level, BlobView* out_view,
                   BlobErrorDetail* out_error = nullptr);

/// Read access to a verified blob. Default-constructed it is empty (valid() is false) and no
/// accessor except valid() may be called. Copying it copies pointers only.
class BlobView {
 public:
  BlobView() = default;

  bool valid() const { return layout_.base != nullptr; }
  std::span<const std::byte> bytes() const { return {layout_.base, layout_.size}; }
  const blob::FileHeader& header() const { return *layout_.header; }
  /// The section table, in file order (unknown sections of a newer minor version included).
  std::span<const blob::SectionEntry> sections() const { return layout_.sections; }
  /// The table entry of a known section kind, or nullptr when the blob lacks it.
  const blob::SectionEntry* find_section(blob::SectionId id) const;
  /// Sections of a newer minor version that this reader skipped.
  int unknown_section_count() const { return layout_.unknown_sections; }
  /// The level the blob was verified at.
  BlobVerifyLevel verified_level() const { return layout_.level; }

  const blob::DatabaseInfo& info() const { return *layout_.info; }
  std::uint32_t pose_count() const { return layout_.info->pose_count; }
  int joint_count() const { return static_cast<int>(layout_.info->joint_count); }
  int feature_dimension() const { return static_cast<int>(layout_.info->feature_dimension); }
  int feature_stride() const { return static_cast<int>(layout_.info->feature_stride); }
  int pca_dimension() const { return static_cast<int>(layout_.info->pca_dimension); }
  int tree_dimension() const { return static_cast<int>(layout_.info->tree_dimension); }
  int reduced_stride() const { return static_cast<int>(layout_.info->reduced_stride); }

  std::span<const blob::JointRecord> joints() const { return layout_.joints; }
  const blob::SensorSetRecord& sensor_set_record() const { return *layout_.sensor_set; }
  /// Per-dimension mean and scale: standardised[i] = (raw[i] - mean[i]) * scale[i].
  std::span<const float> normalisation_mean() const { return {layout_.normalisation, layout_.info->feature_dimension}; }
  std::span<const float> normalisation_scale() const {
    return {layout_.normalisation + layout_.info->feature_stride, layout_.info->feature_dimension};
  }
  /// PCA centre (feature_stride floats, zero padded) and the i-th unit basis vector, i < d.
  const float* projection_centre() const { return layout_.projection; }
  const float* projection_axis(int i) const {
    return layout_.projection + static_cast<std::size_t>(i + 1) * layout_.info->feature_stride;
  }
  /// Standardised weighted features of the pose at a tree position (feature_stride floats).
  const float* feature_row(std::uint32_t tree_position) const {
    return layout_.features + static_cast<std::size_t>(tree_position) * layout_.info->feature_stride;
  }
  /// Reduced coordinates (PCA components, then the residual norm) at a tree position.
  const float* reduced_row(std::uint32_t tree_position) const {
    return layout_.reduced + static_cast<std::size_t>(tree_position) * layout_.info->reduced_stride;
  }
  std::span<const blob::TreeNodeRecord> tree_nodes() const { return layout_.nodes; }
  /// Tree position -> pose index.
  std::span<const std::uint32_t> permutation() const { return layout_.permutation; }
  /// Pose index -> tree position.
  std::span<const std::uint32_t> inverse_permutation() const { return layout_.inverse_permutation; }
  std::span<const blob::AnimatedJointRecord> animated_joints() const { return layout_.animated; }
  std::span<const blob::ClipRecord> clips() const { return layout_.clips; }
  bool has_calibration_pose() const { return layout_.calibration != nullptr; }
  /// True when the blob holds the global pose model (format 1.2).
  bool has_global_model() const { return layout_.global_model.record != nullptr; }
  /// The global pose model; its record is null when has_global_model() is false.
  const GlobalModelView& global_model() const { return layout_.global_model; }
  /// How the bake retargeted each source clip (RTGT, format 1.3): empty when the blob has no
  /// RTGT (no source needed retargeting, or a blob baked before 1.3).
  std::span<const blob::RetargetRecord> retargeting() const { return layout_.retargeting; }
  /// Bytes of one POSE record.
  std::uint32_t pose_record_size() const { return blob::pose_record_size(layout_.info->animated_joint_count); }

  /// Root translation of a pose, metres. pose < pose_count().
  Vec3 root_translation(std::uint32_t pose) const;
  /// Local rotation of joint j in a pose (the constant one for a joint that is not animated).
  /// pose < pose_count(), 0 <= j < joint_count().
  Quat joint_rotation(std::uint32_t pose, JointIndex j) const;

  /// Rebuilds the skeleton. Fails only as Skeleton::add_joint would (never for a verified blob).
  Result load_skeleton(Skeleton* out_skeleton) const;
  /// Rebuilds the sensor set, weights and pelvis forward axis included.
  Result load_sensor_set(SensorSet* out_sensor_set) const;
  /// Fills a full local pose: rotations from POSE/ANIM, the root translation from POSE, the
  /// other translations from the skeleton's rest offsets. invalid_argument for pose out of range
  /// or a null output.
  Result load_pose(std::uint32_t pose, Pose* out_pose) const;
  /// The CALI pose; not_found when the blob has none.
  Result load_calibration_pose(Pose* out_pose) const;
  /// Calibration poses in the blob: 0 without CALI, else 1 + the CALX records. Pose 0 is CALI's;
  /// the others are further T-poses of the sources (performers hold slightly different ones).
  int calibration_pose_count() const;
  /// Loads calibration pose index (0 = CALI) into *out_pose. invalid_argument for a null out
  /// or an invalid view, not_found for an index outside [0, calibration_pose_count()).
  Result load_calibration_pose(int index, Pose* out_pose) const;

  /// Index of the clip holding a pose (binary search), or -1 for pose out of range.
  int clip_of_pose(std::uint32_t pose) const;
  /// The pose `delta` frames after `pose` in the same clip (negative: before), written to
  /// *out_pose; not_found when that frame lies outside the clip, invalid_argument for pose out
  /// of range.
  Result pose_in_same_clip(std::uint32_t pose, std::int32_t delta, std::uint32_t* out_pose) const;

  /// Maps a raw feature vector (feature_dimension() numbers, as SensorFeatureJob computes them)
  /// to the standardised weighted vector the kd-tree holds. invalid_argument for short spans.
  Result standardise(std::span<const float> raw, std::span<float> out_standardised) const;

 private:
  friend Result verify_blob(std::span<const std::byte>, BlobVerifyLevel, BlobView*, BlobErrorDetail*);
  explicit BlobView(const detail::BlobLayout& layout) : layout_(layout) {}

  detail::BlobLayout layout_{};
};

}  // namespace sparsecap
