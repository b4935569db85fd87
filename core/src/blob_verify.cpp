// The blob verifier (docs/blob-format.md, "What the verifier checks"). Every check goes through
// Verifier::fail(), the one choke point that fills the error detail. Range checks are written
// so they cannot overflow: a range [off, off + len) fits a buffer of size bytes iff
// len <= size && off <= size - len. Nothing is read before the check that makes it safe.
#include <cmath>
#include <cstring>

#include "sparsecap/core/blob.h"
#include "sparsecap/core/sensor_features.h"

namespace sparsecap {

namespace {

using blob::SectionEntry;
using blob::SectionId;

constexpr std::uint32_t id_of(SectionId s) { return static_cast<std::uint32_t>(s); }

/// True when none of the n floats is NaN or infinite (exponent bits all ones).
bool all_finite(const float* p, std::size_t n) {
  const auto* bits = static_cast<const std::uint32_t*>(static_cast<const void*>(p));
  std::uint32_t bad = 0;
  for (std::size_t i = 0; i < n; ++i) bad |= static_cast<std::uint32_t>((bits[i] & 0x7f800000u) == 0x7f800000u);
  return bad == 0;
}
bool is_finite(float x) { return all_finite(&x, 1); }

bool all_zero(const std::byte* p, std::size_t n) {
  std::uint8_t acc = 0;
  for (std::size_t i = 0; i < n; ++i) acc |= std::to_integer<std::uint8_t>(p[i]);
  return acc == 0;
}
template <typename T>
bool all_zero(const T& value) {
  return all_zero(static_cast<const std::byte*>(static_cast<const void*>(&value)), sizeof value);
}

/// True when |q|^2 is within tolerance of 1 (and q is finite).
bool unit_quaternion(const float* q) {
  if (!all_finite(q, 4)) return false;
  const float n = q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3];
  return std::fabs(n - 1.0f) <= blob::kUnitQuaternionTolerance;
}

/// A fixed-size character field holds a zero-terminated name: a zero within the field and
/// only zeros after it. min_length 1 also requires it to be non-empty.
bool valid_name(const char* field, std::size_t field_size, std::size_t min_length) {
  std::size_t length = 0;
  while (length < field_size && field[length] != '\0') ++length;
  if (length == field_size || length < min_length) return false;
  for (std::size_t i = length; i < field_size; ++i) {
    if (field[i] != '\0') return false;
  }
  return true;
}

/// The order verify_shapes() checks the derived section shapes in (the global model's first, as
/// they follow from GMOD, then INFO's, in the order of docs/blob-format.md); INFO, GMOD, CALX
/// and RTGT, whose shapes are checked on their own, are not listed. Every other kind is.
constexpr std::array<SectionId, blob::kKnownSectionCount - 4> kShapeCheckOrder = {
    SectionId::kGlobalProjection,
    SectionId::kGlobalPhases,
    SectionId::kGlobalCoefficients,
    SectionId::kGlobalMeanPose,
    SectionId::kSkeleton,
    SectionId::kSensorSet,
    SectionId::kNormalisation,
    SectionId::kProjection,
    SectionId::kFeatures,
    SectionId::kReducedPoints,
    SectionId::kTreeNodes,
    SectionId::kPermutation,
    SectionId::kInversePermutation,
    SectionId::kAnimatedJoints,
    SectionId::kPoses,
    SectionId::kClips,
    SectionId::kCalibrationPose,
};
constexpr bool lists_every_derived_shape() {
  for (const blob::SectionKind& k : blob::kSectionKinds) {
    const bool own = k.id == SectionId::kInfo || k.id == SectionId::kGlobalModel ||
                     k.id == SectionId::kCalibrationPoses || k.id == SectionId::kRetargeting;
    int listed = 0;
    for (const SectionId id : kShapeCheckOrder) listed += id == k.id ? 1 : 0;
    if (listed != (own ? 0 : 1)) return false;
  }
  return true;
}
static_assert(lists_every_derived_shape());

class Verifier {
 public:
  Verifier(std::span<const std::byte> bytes, BlobVerifyLevel level, BlobErrorDetail* detail)
      : base_(bytes.data()), size_(bytes.size()), level_(level), detail_(detail) {}

  Result run(detail::BlobLayout* out_layout);

 private:
  // ---- the choke point
  Result fail(Result code, std::uint32_t section, std::uint64_t offset, std::uint64_t expected, std::uint64_t found,
              const char* what) {
    if (detail_ != nullptr) *detail_ = {code, section, offset, expected, found, what};
    return code;
  }
  Result fail_at(Result code, SectionId section, const void* where, std::uint64_t expected, std::uint64_t found,
                 const char* what) {
    return fail(code, id_of(section), offset_of(where), expected, found, what);
  }

  std::uint64_t offset_of(const void* p) const {
    return static_cast<std::uint64_t>(static_cast<const std::byte*>(p) - base_);
  }
  bool in_range(std::uint64_t offset, std::uint64_t length) const {
    return length <= size_ && offset <= size_ - length;
  }
  template <typename T>
  const T* at(std::uint64_t offset) const {
    return static_cast<const T*>(static_cast<const void*>(base_ + offset));
  }
  const SectionEntry* section(SectionId id) const {
    const int i = blob::known_section_index(id_of(id));
    return known_[static_cast<std::size_t>(i)];
  }
  template <typename T>
  const T* section_data(SectionId id) const {
    return at<T>(section(id)->offset);
  }
  bool newer_minor() const { return header_->format_minor > blob::kFormatMinor; }
  bool full() const { return level_ == BlobVerifyLevel::kFull; }

  Result verify_header();
  Result verify_table();
  Result verify_shapes();
  Result verify_info();
  Result verify_skeleton();
  Result verify_sensor_set();
  Result verify_rows(SectionId id, std::uint64_t rows, std::uint32_t stride, std::uint32_t used, bool check_values,
                     const char* what);
  Result verify_projection();
  Result verify_tree();
  Result verify_permutation();
  Result verify_animated_joints();
  Result verify_poses();
  Result verify_clips();
  Result verify_calibration();
  Result verify_reduced_points();
  Result verify_global_model_record();
  Result verify_global_model();
  Result verify_retargeting();

  const std::byte* base_;
  std::size_t size_;
  BlobVerifyLevel level_;
  BlobErrorDetail* detail_;
  const blob::FileHeader* header_ = nullptr;
  const SectionEntry* table_ = nullptr;
  std::uint32_t section_count_ = 0;
  std::array<const SectionEntry*, blob::kKnownSectionCount> known_{};
  int unknown_sections_ = 0;
  blob::DatabaseInfo info_{};
};

#define SPARSECAP_VERIFY(expr)                         \
  do {                                                 \
    const Result verify_result_ = (expr);              \
    if (failed(verify_result_)) return verify_result_; \
  } while (false)

Result Verifier::verify_header() {
  if (base_ == nullptr || size_ < sizeof(blob::FileHeader)) {
    return fail(Result::blob_truncated, 0, 0, sizeof(blob::FileHeader), size_, "buffer shorter than the header");
  }
  const auto address = reinterpret_cast<std::uintptr_t>(base_);
  if (address % blob::kSectionAlignment != 0) {
    return fail(Result::blob_misaligned, 0, 0, blob::kSectionAlignment, address % blob::kSectionAlignment,
                "buffer start not 64-byte aligned");
  }
  header_ = at<blob::FileHeader>(0);
  const blob::FileHeader& h = *header_;
  if (std::memcmp(h.magic.data(), blob::kMagic.data(), blob::kMagic.size()) != 0) {
    std::uint64_t found = 0;
    std::memcpy(&found, h.magic.data(), sizeof found);
    std::uint64_t expected = 0;
    std::memcpy(&expected, blob::kMagic.data(), sizeof expected);
    return fail(Result::blob_bad_magic, 0, 0, expected, found, "magic");
  }
  if (h.endian_marker != blob::kEndianMarker) {
    return fail(Result::blob_wrong_endianness, 0, offsetof(blob::FileHeader, endian_marker), blob::kEndianMarker,
                h.endian_marker, "byte order marker");
  }
  if (h.format_major != blob::kFormatMajor) {
    return fail(Result::blob_bad_version, 0, offsetof(blob::FileHeader, format_major), blob::kFormatMajor,
                h.format_major, "format major version");
  }
  const std::uint64_t checksum = blob::blob_hash64({base_, offsetof(blob::FileHeader, header_checksum)});
  if (checksum != h.header_checksum) {
    return fail(Result::blob_checksum_mismatch, 0, offsetof(blob::FileHeader, header_checksum), h.header_checksum,
                checksum, "header checksum");
  }
  if (h.size_of_float != sizeof(float) || h.size_of_index != sizeof(std::uint32_t) ||
      h.size_of_header != sizeof(blob::FileHeader) || h.size_of_section_entry != sizeof(SectionEntry) ||
      h.section_alignment != blob::kSectionAlignment) {
    return fail(Result::blob_bad_header, 0, offsetof(blob::FileHeader, size_of_float), 0, 0,
                "type sizes or alignment differ from this reader's");
  }
  if (size_ < h.file_size) {
    return fail(Result::blob_truncated, 0, offsetof(blob::FileHeader, file_size), h.file_size, size_,
                "buffer shorter than the header's file_size");
  }
  if (size_ > h.file_size) {
    return fail(Result::blob_bad_header, 0, offsetof(blob::FileHeader, file_size), h.file_size, size_,
                "buffer longer than the header's file_size");
  }
  if (!newer_minor() && (h.flags != 0 || !all_zero(h.reserved))) {
    return fail(Result::blob_bad_header, 0, offsetof(blob::FileHeader, flags), 0, h.flags,
                "flags or reserved header bytes not zero");
  }
  // The section table.
  if (h.section_count == 0 || h.section_count > blob::kMaxSections) {
    return fail(Result::blob_bad_section_table, 0, offsetof(blob::FileHeader, section_count), blob::kMaxSections,
                h.section_count, "section count not in 1..64");
  }
  if (h.section_table_offset % blob::kSectionAlignment != 0) {
    return fail(Result::blob_misaligned, 0, offsetof(blob::FileHeader, section_table_offset), blob::kSectionAlignment,
                h.section_table_offset % blob::kSectionAlignment, "section table not 64-byte aligned");
  }
  const std::uint64_t table_size = std::uint64_t{h.section_count} * sizeof(SectionEntry);
  if (!in_range(h.section_table_offset, table_size)) {
    return fail(Result::blob_section_out_of_range, 0, offsetof(blob::FileHeader, section_table_offset), size_,
                h.section_table_offset, "section table beyond the end of the file");
  }
  if (h.section_table_offset != blob::round_up(sizeof(blob::FileHeader), blob::kSectionAlignment)) {
    return fail(Result::blob_bad_section_table, 0, offsetof(blob::FileHeader, section_table_offset),
                blob::round_up(sizeof(blob::FileHeader), blob::kSectionAlignment), h.section_table_offset,
                "section table must follow the header");
  }
  const std::uint64_t table_checksum =
      blob::blob_hash64({base_ + h.section_table_offset, static_cast<std::size_t>(table_size)});
  if (table_checksum != h.section_table_checksum) {
    return fail(Result::blob_checksum_mismatch, 0, h.section_table_offset, h.section_table_checksum, table_checksum,
                "section table checksum");
  }
  table_ = at<SectionEntry>(h.section_table_offset);
  section_count_ = h.section_count;
  return Result::ok;
}

// Sections are packed in table order: each starts at the first multiple of 64 after the previous
// one's end (the first after the table), the padding between them is zero, and the file ends
// at the first multiple of 64 after the last one.
Result Verifier::verify_table() {
  std::uint64_t cursor = header_->section_table_offset + std::uint64_t{section_count_} * sizeof(SectionEntry);
  for (std::uint32_t i = 0; i < section_count_; ++i) {
    const SectionEntry& e = table_[i];
    const std::uint64_t entry_offset = offset_of(&e);
    if (!newer_minor() && (e.reserved0 != 0 || !all_zero(e.reserved) || (e.flags & ~blob::kSectionFlagRequired) != 0)) {
      return fail(Result::blob_bad_section_table, e.id, entry_offset, 0, e.flags,
                  "reserved section entry fields not zero");
    }
    if (e.offset % blob::kSectionAlignment != 0) {
      return fail(Result::blob_misaligned, e.id, entry_offset + offsetof(SectionEntry, offset), blob::kSectionAlignment,
                  e.offset % blob::kSectionAlignment, "section not 64-byte aligned");
    }
    if (e.element_size == 0 || e.element_count > e.size / e.element_size ||
        e.element_count * e.element_size != e.size) {
      return fail(Result::blob_bad_section_table, e.id, entry_offset + offsetof(SectionEntry, size), e.element_count,
                  e.element_size == 0 ? 0 : e.size / e.element_size,
                  "section size is not element_count * element_size");
    }
    if (!in_range(e.offset, e.size)) {
      return fail(Result::blob_section_out_of_range, e.id, entry_offset + offsetof(SectionEntry, offset), size_,
                  e.offset, "section beyond the end of the file");
    }
    const std::uint64_t expected_offset = blob::round_up(cursor, blob::kSectionAlignment);
    if (e.offset != expected_offset) {
      return fail(Result::blob_bad_section_table, e.id, entry_offset + offsetof(SectionEntry, offset), expected_offset,
                  e.offset, "sections not packed in table order");
    }
    if (!all_zero(base_ + cursor, e.offset - cursor)) {
      return fail(Result::blob_bad_value, e.id, cursor, 0, 0, "padding before a section not zero");
    }
    cursor = e.offset + e.size;

    const int known = blob::known_section_index(e.id);
    bool bulk = false;
    if (known >= 0) {
      const auto k = static_cast<std::size_t>(known);
      if (known_[k] != nullptr) {
        return fail(Result::blob_bad_section_table, e.id, entry_offset, 1, 2, "section listed twice");
      }
      const blob::SectionKind& kind = blob::kSectionKinds[k];
      const std::uint16_t introduced = kind.minor;
      if (header_->format_minor < introduced) {
        return fail(Result::blob_bad_section_table, e.id, entry_offset, introduced, header_->format_minor,
                    "section newer than the blob's minor version");
      }
      if (e.version != 1) {
        return fail(Result::blob_bad_version, e.id, entry_offset + offsetof(SectionEntry, version), 1, e.version,
                    "section layout version");
      }
      known_[k] = &e;
      bulk = kind.bulk;
    } else {
      if (!newer_minor()) {
        return fail(Result::blob_bad_section_table, e.id, entry_offset, 0, e.id,
                    "unknown section in a blob of this reader's minor version");
      }
      if ((e.flags & blob::kSectionFlagRequired) != 0) {
        return fail(Result::blob_unsupported_section, e.id, entry_offset, 0, e.id, "unknown section marked required");
      }
      ++unknown_sections_;
      bulk = true;  // unknown contents: checksum only at the full level
    }
    if (full() || !bulk) {
      const std::uint64_t checksum = blob::blob_hash64({base_ + e.offset, static_cast<std::size_t>(e.size)});
      if (checksum != e.checksum) {
        return fail(Result::blob_checksum_mismatch, e.id, e.offset, e.checksum, checksum, "section checksum");
      }
    }
  }
  const std::uint64_t expected_end = blob::round_up(cursor, blob::kSectionAlignment);
  if (header_->file_size != expected_end) {
    return fail(Result::blob_bad_section_table, 0, cursor, expected_end, header_->file_size,
                "file does not end after the last section");
  }
  if (!all_zero(base_ + cursor, header_->file_size - cursor)) {
    return fail(Result::blob_bad_value, 0, cursor, 0, 0, "padding after the last section not zero");
  }
  for (std::size_t k = 0; k < known_.size(); ++k) {
    if (known_[k] == nullptr && blob::kSectionKinds[k].presence == blob::SectionPresence::kAlways) {
      return fail(Result::blob_missing_section, id_of(blob::kKnownSections[k]), 0, id_of(blob::kKnownSections[k]), 0,
                  "required section missing");
    }
  }
  return Result::ok;
}

Result Verifier::verify_info() {
  const SectionEntry* e = section(SectionId::kInfo);
  if (e->element_count != 1 || e->element_size != sizeof(blob::DatabaseInfo)) {
    return fail(Result::blob_bad_count, e->id, offset_of(e), sizeof(blob::DatabaseInfo), e->element_size,
                "INFO must hold one 256-byte record");
  }
  std::memcpy(&info_, base_ + e->offset, sizeof info_);
  const blob::DatabaseInfo& in = info_;
  const auto where = [&](const void* field) {
    return e->offset + static_cast<std::uint64_t>(static_cast<const std::byte*>(field) -
                                                  static_cast<const std::byte*>(static_cast<const void*>(&in)));
  };
  const auto bad = [&](const void* field, std::uint64_t expected, std::uint64_t found, const char* what) {
    return fail(Result::blob_bad_count, e->id, where(field), expected, found, what);
  };
  if (in.pose_count == 0 || in.pose_count > blob::kMaxPoseCount) {
    return bad(&in.pose_count, blob::kMaxPoseCount, in.pose_count, "pose count not in 1..2^31-1");
  }
  if (in.joint_count == 0 || in.joint_count > static_cast<std::uint32_t>(kMaxJoints)) {
    return bad(&in.joint_count, kMaxJoints, in.joint_count, "joint count not in 1..kMaxJoints");
  }
  if (in.animated_joint_count > in.joint_count) {
    return bad(&in.animated_joint_count, in.joint_count, in.animated_joint_count, "more animated joints than joints");
  }
  if (in.clip_count == 0 || in.clip_count > in.pose_count || in.clip_count > blob::kMaxClipCount) {
    return bad(&in.clip_count, in.pose_count, in.clip_count, "clip count not in 1..pose count");
  }
  if (in.feature_dimension == 0 || in.feature_dimension > static_cast<std::uint32_t>(kMaxFeatureDimension)) {
    return bad(&in.feature_dimension, kMaxFeatureDimension, in.feature_dimension,
               "feature dimension not in 1..kMaxFeatureDimension");
  }
  const auto stride = static_cast<std::uint32_t>(blob::round_up(in.feature_dimension, blob::kFeatureStrideMultiple));
  if (in.feature_stride != stride) {
    return bad(&in.feature_stride, stride, in.feature_stride, "feature stride is not D rounded up to 8");
  }
  if (in.pca_dimension == 0 || in.pca_dimension >= blob::kMaxTreeDimension || in.pca_dimension > in.feature_dimension) {
    return bad(&in.pca_dimension, in.feature_dimension, in.pca_dimension, "PCA dimension not in 1..min(D, 31)");
  }
  if (in.tree_dimension != in.pca_dimension + 1) {
    return bad(&in.tree_dimension, in.pca_dimension + 1, in.tree_dimension, "tree dimension is not d + 1");
  }
  const auto reduced_stride =
      static_cast<std::uint32_t>(blob::round_up(in.tree_dimension, blob::kReducedStrideMultiple));
  if (in.reduced_stride != reduced_stride) {
    return bad(&in.reduced_stride, reduced_stride, in.reduced_stride, "reduced stride is not m rounded up to 4");
  }
  if (in.max_leaf_size == 0 || in.max_leaf_size > blob::kMaxLeafSize) {
    return bad(&in.max_leaf_size, blob::kMaxLeafSize, in.max_leaf_size, "leaf size not in 1..256");
  }
  if (in.leaf_count == 0 || in.leaf_count > in.pose_count || in.node_count != 2 * in.leaf_count - 1) {
    return bad(&in.node_count, 2 * std::uint64_t{in.leaf_count} - 1, in.node_count,
               "node count is not 2 * leaf count - 1 (leaves <= poses)");
  }
  if (in.tree_depth == 0 || in.tree_depth > blob::kMaxTreeDepth) {
    return bad(&in.tree_depth, blob::kMaxTreeDepth, in.tree_depth, "tree depth not in 1..kMaxTreeDepth");
  }
  const std::uint32_t known_flags = blob::kInfoFlagHasCalibrationPose | blob::kInfoFlagCalibrationSourceMask;
  if (!newer_minor() && ((in.flags & ~known_flags) != 0 || !all_zero(in.reserved))) {
    return fail(Result::blob_bad_value, e->id, where(&in.flags), 0, in.flags, "unknown INFO flags or reserved bytes");
  }
  const bool has_calibration = (in.flags & blob::kInfoFlagHasCalibrationPose) != 0;
  if (!has_calibration && (in.flags & blob::kInfoFlagCalibrationSourceMask) != 0) {
    return fail(Result::blob_bad_value, e->id, where(&in.flags), 0, in.flags, "a calibration pose source without CALI");
  }
  if (has_calibration != (section(SectionId::kCalibrationPose) != nullptr)) {
    return fail(has_calibration ? Result::blob_missing_section : Result::blob_bad_count,
                id_of(SectionId::kCalibrationPose), where(&in.flags), has_calibration, !has_calibration,
                "CALI present iff INFO says so");
  }
  if (!is_finite(in.explained_variance) || in.explained_variance < 0.0f || in.explained_variance > 1.0001f ||
      !is_finite(in.total_variance) || in.total_variance < 0.0f) {
    return fail(Result::blob_bad_value, e->id, where(&in.explained_variance), 0, 0,
                "explained or total variance not finite or out of range");
  }
  for (std::uint32_t i = 0; i < blob::kMaxTreeDimension; ++i) {
    const float v = in.component_variance[i];
    if (!is_finite(v) || v < 0.0f || (i >= in.pca_dimension && v != 0.0f)) {
      return fail(Result::blob_bad_value, e->id, where(&in.component_variance[i]), 0, i,
                  "component variance not finite, negative or set beyond d");
    }
  }
  return Result::ok;
}

// Element counts and sizes of every section against INFO (and the global model's against
// GMOD), from blob::kSectionKinds.
Result Verifier::verify_shapes() {
  const blob::DatabaseInfo& in = info_;
  const std::uint32_t calibration_size = blob::calibration_record_size(in.joint_count);
  if (const SectionEntry* e = section(SectionId::kCalibrationPoses)) {
    if (section(SectionId::kCalibrationPose) == nullptr) {
      return fail(Result::blob_missing_section, id_of(SectionId::kCalibrationPose), offset_of(e), 0, 0,
                  "further calibration poses without the first (CALX without CALI)");
    }
    if (e->element_size != calibration_size) {
      return fail(Result::blob_bad_count, e->id, offset_of(&e->element_size), calibration_size, e->element_size,
                  "element size disagrees with INFO");
    }
    if (e->element_count < 1 || e->element_count > blob::kMaxExtraCalibrationPoses) {
      return fail(Result::blob_bad_count, e->id, offset_of(&e->element_count), blob::kMaxExtraCalibrationPoses,
                  e->element_count, "further calibration poses not in 1..16");
    }
  }
  if (const SectionEntry* e = section(SectionId::kRetargeting)) {
    if (e->element_size != sizeof(blob::RetargetRecord)) {
      return fail(Result::blob_bad_count, e->id, offset_of(&e->element_size), sizeof(blob::RetargetRecord),
                  e->element_size, "RTGT records are not 96 bytes");
    }
    if (e->element_count < 1 || e->element_count > blob::kMaxRetargetSources) {
      return fail(Result::blob_bad_count, e->id, offset_of(&e->element_count), blob::kMaxRetargetSources,
                  e->element_count, "retargeted source count not in 1..2^20");
    }
  }
  SPARSECAP_VERIFY(verify_global_model_record());
  blob::SectionCounts counts;
  counts.joint_count = in.joint_count;
  counts.pose_count = in.pose_count;
  counts.animated_joint_count = in.animated_joint_count;
  counts.clip_count = in.clip_count;
  counts.feature_stride = in.feature_stride;
  counts.pca_dimension = in.pca_dimension;
  counts.reduced_stride = in.reduced_stride;
  counts.node_count = in.node_count;
  if (section(SectionId::kGlobalModel) != nullptr) {
    const auto* g = section_data<blob::GlobalModelRecord>(SectionId::kGlobalModel);
    counts.global_feature_count = g->feature_count;
    counts.global_output_joint_count = g->output_joint_count;
    counts.global_output_dimension = g->output_dimension;
  }
  for (const SectionId id : kShapeCheckOrder) {
    const SectionEntry* e = section(id);
    if (e == nullptr) continue;  // an optional section (CALI, or the whole global model) absent
    const blob::SectionKind& kind = *blob::section_kind(id_of(id));
    const blob::SectionShape shape = blob::section_shape(kind, counts);
    if (kind.presence == blob::SectionPresence::kGlobalModel) {
      if (e->element_size != shape.element_size || e->element_count != shape.element_count) {
        return fail(Result::blob_bad_count, e->id, offset_of(&e->element_count), shape.element_count, e->element_count,
                    "global model section shape disagrees with GMOD");
      }
      continue;
    }
    if (e->element_size != shape.element_size) {
      return fail(Result::blob_bad_count, e->id, offset_of(&e->element_size), shape.element_size, e->element_size,
                  "element size disagrees with INFO");
    }
    if (e->element_count != shape.element_count) {
      return fail(Result::blob_bad_count, e->id, offset_of(&e->element_count), shape.element_count, e->element_count,
                  "element count disagrees with INFO");
    }
  }
  return Result::ok;
}

Result Verifier::verify_skeleton() {
  const auto* joints = section_data<blob::JointRecord>(SectionId::kSkeleton);
  const std::uint32_t n = info_.joint_count;
  for (std::uint32_t j = 0; j < n; ++j) {
    const blob::JointRecord& r = joints[j];
    if (!valid_name(r.name.data(), r.name.size(), 1)) {
      return fail_at(Result::blob_bad_skeleton, SectionId::kSkeleton, &r, 0, j,
                     "joint name empty, unterminated or not zero-padded");
    }
    for (std::uint32_t k = 0; k < j; ++k) {
      if (std::memcmp(joints[k].name.data(), r.name.data(), r.name.size()) == 0) {
        return fail_at(Result::blob_bad_skeleton, SectionId::kSkeleton, &r, k, j, "duplicate joint name");
      }
    }
    const bool parent_ok = j == 0 ? r.parent == kNoJoint : (r.parent >= 0 && static_cast<std::uint32_t>(r.parent) < j);
    if (!parent_ok) {
      return fail_at(Result::blob_bad_skeleton, SectionId::kSkeleton, &r.parent, j,
                     static_cast<std::uint64_t>(r.parent),
                     "joint parent does not precede the joint (or the root has a parent)");
    }
    if (r.has_end_site > 1 || r.reserved0 != 0 || r.reserved1 != 0) {
      return fail_at(Result::blob_bad_skeleton, SectionId::kSkeleton, &r.has_end_site, 0, r.has_end_site,
                     "end site flag not 0/1 or reserved bytes not zero");
    }
    if (!all_finite(r.rest_offset.data(), 3) || !all_finite(r.end_site_offset.data(), 3)) {
      return fail_at(Result::blob_bad_skeleton, SectionId::kSkeleton, &r.rest_offset, 0, j, "joint offset not finite");
    }
    if (r.has_end_site == 0 && !all_zero(r.end_site_offset)) {
      return fail_at(Result::blob_bad_skeleton, SectionId::kSkeleton, &r.end_site_offset, 0, j,
                     "end site offset set on a joint without an end site");
    }
  }
  return Result::ok;
}

Result Verifier::verify_sensor_set() {
  const auto* s = section_data<blob::SensorSetRecord>(SectionId::kSensorSet);
  if (s->sensor_count == 0 || s->sensor_count > static_cast<std::uint32_t>(kMaxSensors)) {
    return fail_at(Result::blob_bad_count, SectionId::kSensorSet, &s->sensor_count, kMaxSensors, s->sensor_count,
                   "sensor count not in 1..kMaxSensors");
  }
  if (!all_finite(s->weights.data(), s->weights.size()) || !all_finite(s->pelvis_forward_local.data(), 3)) {
    return fail_at(Result::blob_bad_value, SectionId::kSensorSet, &s->weights, 0, 0,
                   "metric weights or pelvis forward axis not finite");
  }
  int per_sensor = 0;
  for (int t = 0; t < kFeatureTermCount; ++t) {
    const float w = s->weights[static_cast<std::size_t>(t)];
    if (w < 0.0f) {
      return fail_at(Result::blob_bad_value, SectionId::kSensorSet, &s->weights[static_cast<std::size_t>(t)], 0,
                     static_cast<std::uint64_t>(t), "negative metric weight");
    }
    if (w > 0.0f) per_sensor += feature_term_width(static_cast<FeatureTerm>(t));
  }
  const std::uint64_t dimension = static_cast<std::uint64_t>(per_sensor) * s->sensor_count;
  if (s->feature_dimension != info_.feature_dimension || dimension != info_.feature_dimension) {
    return fail_at(Result::blob_bad_count, SectionId::kSensorSet, &s->feature_dimension, info_.feature_dimension,
                   dimension, "feature dimension disagrees with INFO or with the weights and sensor count");
  }
  const float* f = s->pelvis_forward_local.data();
  if (f[0] * f[0] + f[1] * f[1] + f[2] * f[2] < 1e-12f) {
    return fail_at(Result::blob_bad_value, SectionId::kSensorSet, f, 0, 0, "pelvis forward axis is zero");
  }
  if (s->reserved0 != 0) {
    return fail_at(Result::blob_bad_value, SectionId::kSensorSet, &s->reserved0, 0, s->reserved0,
                   "reserved bytes not zero");
  }
  for (std::uint32_t i = 0; i < static_cast<std::uint32_t>(kMaxSensors); ++i) {
    const blob::SensorRecord& r = s->sensors[i];
    if (i >= s->sensor_count) {
      if (!all_zero(r)) {
        return fail_at(Result::blob_bad_value, SectionId::kSensorSet, &r, 0, i, "unused sensor slot not zero");
      }
      continue;
    }
    if (!valid_name(r.name.data(), r.name.size(), 1)) {
      return fail_at(Result::blob_bad_value, SectionId::kSensorSet, &r, 0, i,
                     "sensor name empty, unterminated or not zero-padded");
    }
    for (std::uint32_t k = 0; k < i; ++k) {
      if (std::memcmp(s->sensors[k].name.data(), r.name.data(), r.name.size()) == 0) {
        return fail_at(Result::blob_bad_value, SectionId::kSensorSet, &r, k, i, "duplicate sensor name");
      }
    }
    if (r.joint < 0 || static_cast<std::uint32_t>(r.joint) >= info_.joint_count) {
      return fail_at(Result::blob_bad_count, SectionId::kSensorSet, &r.joint, info_.joint_count,
                     static_cast<std::uint64_t>(r.joint), "sensor joint out of range");
    }
    if (r.reserved0 != 0 || r.reserved1 != 0) {
      return fail_at(Result::blob_bad_value, SectionId::kSensorSet, &r.reserved0, 0, i, "reserved bytes not zero");
    }
  }
  return Result::ok;
}

// Rows of `stride` floats of which the first `used` are values: padding lanes must be zero,
// values finite when check_values.
Result Verifier::verify_rows(SectionId id, std::uint64_t rows, std::uint32_t stride, std::uint32_t used,
                             bool check_values, const char* what) {
  const auto* data = section_data<float>(id);
  for (std::uint64_t r = 0; r < rows; ++r) {
    const float* row = data + r * stride;
    if (check_values && !all_finite(row, used)) {
      return fail_at(Result::blob_bad_value, id, row, r, 0, what);
    }
    if (stride > used && !all_zero(static_cast<const std::byte*>(static_cast<const void*>(row + used)),
                                   (stride - used) * sizeof(float))) {
      return fail_at(Result::blob_bad_value, id, row + used, 0, r, "row padding not zero");
    }
  }
  return Result::ok;
}

Result Verifier::verify_projection() {
  const std::uint32_t stride = info_.feature_stride, dim = info_.feature_dimension;
  SPARSECAP_VERIFY(verify_rows(SectionId::kNormalisation, 2, stride, dim, true, "normalisation not finite"));
  const auto* scale = section_data<float>(SectionId::kNormalisation) + stride;
  for (std::uint32_t i = 0; i < dim; ++i) {
    if (scale[i] < 0.0f) {
      return fail_at(Result::blob_bad_value, SectionId::kNormalisation, scale + i, 0, i, "negative feature scale");
    }
  }
  SPARSECAP_VERIFY(verify_rows(SectionId::kProjection, std::uint64_t{info_.pca_dimension} + 1, stride, dim, true,
                               "projection not finite"));
  // The basis must be orthonormal: the tree's reduced distance is a lower bound of the full
  // distance only for an orthonormal projection.
  const float* basis = section_data<float>(SectionId::kProjection) + stride;
  for (std::uint32_t a = 0; a < info_.pca_dimension; ++a) {
    for (std::uint32_t b = a; b < info_.pca_dimension; ++b) {
      double dot = 0.0;
      for (std::uint32_t i = 0; i < dim; ++i) {
        dot += static_cast<double>(basis[a * stride + i]) * static_cast<double>(basis[b * stride + i]);
      }
      const double expected = a == b ? 1.0 : 0.0;
      if (std::fabs(dot - expected) > blob::kOrthonormalTolerance) {
        return fail_at(Result::blob_bad_value, SectionId::kProjection, basis + b * stride, a, b,
                       "PCA basis not orthonormal");
      }
    }
  }
  return Result::ok;
}

// Pre-order walk with a fixed stack. The k-th node visited must be record k, each inner node's
// left child is the next record and its right child is the record after the left subtree, and
// children split their parent's range [begin, end) at the left child's end. So the walk visits
// every record exactly once (no cycles, no sharing, no orphans), in at most node_count steps,
// and the leaves tile [0, N) in order: every point is covered exactly once.
Result Verifier::verify_tree() {
  const auto* nodes = section_data<blob::TreeNodeRecord>(SectionId::kTreeNodes);
  const std::uint32_t count = info_.node_count;
  const std::uint32_t m = info_.tree_dimension;
  struct Pending {
    std::uint32_t node, begin, end, depth;
    std::uint32_t split_dim;  // constraint of this child's points: coordinate >= bound
    float bound;
  };
  struct Constraint {
    std::uint32_t dim;
    float bound;
    bool upper;  // true: coordinate <= bound; false: coordinate >= bound
  };
  std::array<Pending, blob::kMaxTreeDepth> stack{};
  std::array<Constraint, blob::kMaxTreeDepth + 1> path{};  // path[depth] constrains the node at depth
  std::size_t top = 0;
  Pending current{0, 0, info_.pose_count, 1, 0, 0.0f};
  std::uint32_t next = 0, cursor = 0, leaves = 0, max_depth = 0;
  const float* reduced = section_data<float>(SectionId::kReducedPoints);
  const std::uint32_t reduced_stride = info_.reduced_stride;
  for (;;) {
    if (current.node != next || next >= count) {
      return fail_at(Result::blob_bad_tree, SectionId::kTreeNodes, nodes + (next < count ? next : 0), next,
                     current.node, "node not in depth-first pre-order, or more nodes reachable than listed");
    }
    const blob::TreeNodeRecord& n = nodes[current.node];
    ++next;
    if (n.reserved != 0 || n.kind > blob::kNodeLeaf) {
      return fail_at(Result::blob_bad_tree, SectionId::kTreeNodes, &n, 0, n.kind, "bad node kind or reserved field");
    }
    if (n.begin != current.begin || n.end != current.end || n.begin >= n.end) {
      return fail_at(Result::blob_bad_tree, SectionId::kTreeNodes, &n.begin, current.begin, n.begin,
                     "node range empty or not its parent's split");
    }
    if (current.depth > info_.tree_depth) {
      return fail_at(Result::blob_bad_tree, SectionId::kTreeNodes, &n, info_.tree_depth, current.depth,
                     "tree deeper than INFO says");
    }
    if (current.depth > max_depth) max_depth = current.depth;
    if (n.kind == blob::kNodeLeaf) {
      if (n.split_dim != 0 || n.right_child != 0 || n.split_low != 0.0f || n.split_high != 0.0f) {
        return fail_at(Result::blob_bad_tree, SectionId::kTreeNodes, &n, 0, current.node, "leaf with split fields set");
      }
      if (n.end - n.begin > info_.max_leaf_size) {
        return fail_at(Result::blob_bad_tree, SectionId::kTreeNodes, &n, info_.max_leaf_size, n.end - n.begin,
                       "leaf larger than the maximum leaf size");
      }
      if (n.begin != cursor) {
        return fail_at(Result::blob_bad_tree, SectionId::kTreeNodes, &n, cursor, n.begin,
                       "leaves do not tile the points");
      }
      cursor = n.end;
      ++leaves;
      if (full()) {
        // Every point of the leaf satisfies the split bounds of all its ancestors.
        for (std::uint32_t p = n.begin; p < n.end; ++p) {
          const float* point = reduced + std::size_t{p} * reduced_stride;
          for (std::uint32_t d = 2; d <= current.depth; ++d) {
            const Constraint& c = path[d];
            const float v = point[c.dim];
            if (c.upper ? !(v <= c.bound) : !(v >= c.bound)) {
              return fail_at(Result::blob_bad_tree, SectionId::kReducedPoints, point + c.dim, current.node, p,
                             "point outside the split bounds of its ancestors");
            }
          }
        }
      }
      if (top == 0) break;
      current = stack[--top];
      path[current.depth] = {current.split_dim, current.bound, false};
      continue;
    }
    // Inner node.
    if (n.split_dim >= m || !is_finite(n.split_low) || !is_finite(n.split_high) || !(n.split_low <= n.split_high)) {
      return fail_at(Result::blob_bad_tree, SectionId::kTreeNodes, &n.split_dim, m, n.split_dim,
                     "split dimension out of range or split bounds not finite and ordered");
    }
    if (n.right_child >= count) {
      return fail_at(Result::blob_bad_tree, SectionId::kTreeNodes, &n.right_child, count, n.right_child,
                     "right child out of range");
    }
    if (n.right_child <= current.node + 1) {
      return fail_at(Result::blob_bad_tree, SectionId::kTreeNodes, &n.right_child, current.node + 2, n.right_child,
                     "right child does not follow the left subtree (cycle)");
    }
    const std::uint32_t mid = nodes[current.node + 1].end;  // current.node + 1 < right_child < count
    if (!(mid > n.begin && mid < n.end)) {
      return fail_at(Result::blob_bad_tree, SectionId::kTreeNodes, &nodes[current.node + 1].end, n.end, mid,
                     "left child's range does not split its parent's");
    }
    if (top >= stack.size() || current.depth >= blob::kMaxTreeDepth) {
      return fail_at(Result::blob_bad_tree, SectionId::kTreeNodes, &n, blob::kMaxTreeDepth, current.depth + 1,
                     "tree deeper than kMaxTreeDepth");
    }
    stack[top++] = {n.right_child, mid, n.end, current.depth + 1, n.split_dim, n.split_high};
    current = {current.node + 1, n.begin, mid, current.depth + 1, 0, 0.0f};
    path[current.depth] = {n.split_dim, n.split_low, true};
  }
  if (next != count) {
    return fail_at(Result::blob_bad_tree, SectionId::kTreeNodes, nodes + next, count, next,
                   "nodes not reachable from the root");
  }
  if (cursor != info_.pose_count || leaves != info_.leaf_count || max_depth != info_.tree_depth) {
    return fail_at(Result::blob_bad_tree, SectionId::kTreeNodes, nodes, info_.leaf_count, leaves,
                   "leaves, coverage or depth disagree with INFO");
  }
  return Result::ok;
}

// p[inv[i]] == i for every i, with every value in range, proves p is a bijection of [0, N):
// it is onto, and onto on a finite set of the same size is one-to-one.
Result Verifier::verify_permutation() {
  const auto* p = section_data<std::uint32_t>(SectionId::kPermutation);
  const auto* inv = section_data<std::uint32_t>(SectionId::kInversePermutation);
  const std::uint32_t n = info_.pose_count;
  for (std::uint32_t i = 0; i < n; ++i) {
    if (p[i] >= n) {
      return fail_at(Result::blob_bad_permutation, SectionId::kPermutation, p + i, n, p[i], "pose index out of range");
    }
    if (inv[i] >= n) {
      return fail_at(Result::blob_bad_permutation, SectionId::kInversePermutation, inv + i, n, inv[i],
                     "tree position out of range");
    }
  }
  for (std::uint32_t i = 0; i < n; ++i) {
    if (p[inv[i]] != i) {
      return fail_at(Result::blob_bad_permutation, SectionId::kInversePermutation, inv + i, i, p[inv[i]],
                     "permutation[inverse[i]] != i");
    }
  }
  return Result::ok;
}

Result Verifier::verify_animated_joints() {
  const auto* a = section_data<blob::AnimatedJointRecord>(SectionId::kAnimatedJoints);
  std::int32_t next_slot = 0;
  for (std::uint32_t j = 0; j < info_.joint_count; ++j) {
    const blob::AnimatedJointRecord& r = a[j];
    if (r.reserved != 0) {
      return fail_at(Result::blob_bad_value, SectionId::kAnimatedJoints, &r, 0, r.reserved, "reserved bytes not zero");
    }
    if (r.slot != -1) {
      if (r.slot != next_slot) {
        return fail_at(Result::blob_bad_count, SectionId::kAnimatedJoints, &r.slot,
                       static_cast<std::uint64_t>(next_slot), static_cast<std::uint64_t>(r.slot),
                       "animated slots not consecutive in joint order");
      }
      ++next_slot;
    }
    if (!unit_quaternion(r.constant_rotation.data())) {
      return fail_at(Result::blob_bad_value, SectionId::kAnimatedJoints, &r.constant_rotation, 0, j,
                     "constant rotation not a unit quaternion");
    }
  }
  if (static_cast<std::uint32_t>(next_slot) != info_.animated_joint_count) {
    return fail_at(Result::blob_bad_count, SectionId::kAnimatedJoints, a, info_.animated_joint_count,
                   static_cast<std::uint64_t>(next_slot), "animated joint count disagrees with INFO");
  }
  return Result::ok;
}

Result Verifier::verify_poses() {
  const std::byte* data = base_ + section(SectionId::kPoses)->offset;
  const std::uint32_t record = blob::pose_record_size(info_.animated_joint_count);
  for (std::uint32_t i = 0; i < info_.pose_count; ++i) {
    const auto* f = static_cast<const float*>(static_cast<const void*>(data + std::size_t{i} * record));
    if (!all_finite(f, 3)) {
      return fail_at(Result::blob_bad_value, SectionId::kPoses, f, 0, i, "root translation not finite");
    }
    for (std::uint32_t s = 0; s < info_.animated_joint_count; ++s) {
      if (!unit_quaternion(f + 3 + 4 * s)) {
        return fail_at(Result::blob_bad_value, SectionId::kPoses, f + 3 + 4 * s, s, i,
                       "joint rotation not a unit quaternion");
      }
    }
  }
  return Result::ok;
}

Result Verifier::verify_clips() {
  const auto* clips = section_data<blob::ClipRecord>(SectionId::kClips);
  std::uint32_t cursor = 0;
  for (std::uint32_t c = 0; c < info_.clip_count; ++c) {
    const blob::ClipRecord& r = clips[c];
    if (!valid_name(r.name.data(), r.name.size(), 0)) {
      return fail_at(Result::blob_bad_clip_table, SectionId::kClips, &r, 0, c,
                     "clip name unterminated or not zero-padded");
    }
    if (r.first_pose != cursor) {
      return fail_at(Result::blob_bad_clip_table, SectionId::kClips, &r.first_pose, cursor, r.first_pose,
                     "clips do not tile the poses");
    }
    if (r.pose_count == 0 || r.pose_count > info_.pose_count - cursor) {
      return fail_at(Result::blob_bad_clip_table, SectionId::kClips, &r.pose_count, info_.pose_count - cursor,
                     r.pose_count, "clip pose count zero or past the last pose");
    }
    if (!is_finite(r.rate_hz) || !(r.rate_hz > 0.0f)) {
      return fail_at(Result::blob_bad_clip_table, SectionId::kClips, &r.rate_hz, 0, c,
                     "clip rate not finite and positive");
    }
    if (!all_zero(r.reserved)) {
      return fail_at(Result::blob_bad_value, SectionId::kClips, &r.reserved, 0, c, "reserved bytes not zero");
    }
    cursor += r.pose_count;
  }
  if (cursor != info_.pose_count) {
    return fail_at(Result::blob_bad_clip_table, SectionId::kClips, clips, info_.pose_count, cursor,
                   "clips do not cover every pose");
  }
  return Result::ok;
}

Result Verifier::verify_calibration() {
  for (const SectionId id : {SectionId::kCalibrationPose, SectionId::kCalibrationPoses}) {
    const SectionEntry* e = section(id);
    if (e == nullptr) continue;
    const std::uint32_t stride = blob::calibration_record_size(info_.joint_count) / sizeof(float);
    for (std::uint64_t r = 0; r < e->element_count; ++r) {
      const float* f = at<float>(e->offset) + r * stride;
      if (!all_finite(f, 3) || f[3] != 0.0f) {
        return fail_at(Result::blob_bad_value, id, f, 0, r,
                       "calibration root translation not finite or padding not zero");
      }
      for (std::uint32_t j = 0; j < info_.joint_count; ++j) {
        if (!unit_quaternion(f + 4 + 4 * j)) {
          return fail_at(Result::blob_bad_value, id, f + 4 + 4 * j, 0, j, "calibration rotation not a unit quaternion");
        }
      }
    }
  }
  return Result::ok;
}

Result Verifier::verify_reduced_points() {
  const std::uint32_t m = info_.tree_dimension;
  SPARSECAP_VERIFY(verify_rows(SectionId::kReducedPoints, info_.pose_count, info_.reduced_stride, m, true,
                               "reduced point not finite"));
  const float* reduced = section_data<float>(SectionId::kReducedPoints);
  for (std::uint32_t p = 0; p < info_.pose_count; ++p) {
    const float* r = reduced + std::size_t{p} * info_.reduced_stride + (m - 1);
    if (!(*r >= 0.0f)) {
      return fail_at(Result::blob_bad_value, SectionId::kReducedPoints, r, 0, p, "negative residual norm");
    }
  }
  return Result::ok;
}

// GMOD holds one record whose counts are in range; the other four sections are all present with
// it, or all absent (their shapes, which follow from it and INFO, are checked by verify_shapes()).
Result Verifier::verify_global_model_record() {
  const SectionEntry* model = section(SectionId::kGlobalModel);
  for (const SectionId id : blob::kGlobalModelSections) {
    if ((section(id) == nullptr) != (model == nullptr)) {
      return fail(Result::blob_missing_section, id_of(id), 0, id_of(SectionId::kGlobalModel), id_of(id),
                  "global model sections not all present (GMOD, GPRJ, GPHS, GCOE, GMEA)");
    }
  }
  if (model == nullptr) return Result::ok;
  if (model->element_count != 1 || model->element_size != sizeof(blob::GlobalModelRecord)) {
    return fail(Result::blob_bad_count, model->id, offset_of(model), sizeof(blob::GlobalModelRecord),
                model->element_size, "GMOD must hold one 256-byte record");
  }
  const auto* g = section_data<blob::GlobalModelRecord>(SectionId::kGlobalModel);
  const auto bad = [&](const void* field, std::uint64_t expected, std::uint64_t found, const char* what) {
    return fail_at(Result::blob_bad_count, SectionId::kGlobalModel, field, expected, found, what);
  };
  if (g->feature_count == 0 || g->feature_count > blob::kMaxGlobalFeatures) {
    return bad(&g->feature_count, blob::kMaxGlobalFeatures, g->feature_count, "random feature count not in 1..8192");
  }
  if (g->input_dimension != info_.feature_dimension) {
    return bad(&g->input_dimension, info_.feature_dimension, g->input_dimension,
               "global model input dimension is not the feature dimension");
  }
  if (g->output_joint_count == 0 || g->output_joint_count >= info_.joint_count) {
    return bad(&g->output_joint_count, info_.joint_count - 1, g->output_joint_count,
               "global model output joints not in 1..joint count - 1");
  }
  if (g->output_dimension != 3 * g->output_joint_count) {
    return bad(&g->output_dimension, 3 * std::uint64_t{g->output_joint_count}, g->output_dimension,
               "global model output dimension is not 3 x its joints");
  }
  if (g->candidate_count > blob::kMaxRidgeCandidates) {
    return bad(&g->candidate_count, blob::kMaxRidgeCandidates, g->candidate_count,
               "more than 8 regulariser candidates");
  }
  return Result::ok;
}

// The global model's values: finite, in range, zero where reserved; its joints valid.
Result Verifier::verify_global_model() {
  if (section(SectionId::kGlobalModel) == nullptr) return Result::ok;
  const auto* g = section_data<blob::GlobalModelRecord>(SectionId::kGlobalModel);
  const auto bad_value = [&](const void* field, std::uint64_t found, const char* what) {
    return fail_at(Result::blob_bad_value, SectionId::kGlobalModel, field, 0, found, what);
  };
  if (!is_finite(g->bandwidth) || !(g->bandwidth > 0.0f) || !is_finite(g->bandwidth_factor) ||
      !(g->bandwidth_factor > 0.0f)) {
    return bad_value(&g->bandwidth, 0, "global model bandwidth not finite and positive");
  }
  if (!is_finite(g->ridge) || !(g->ridge > 0.0f) || !is_finite(g->validation_rotation_deg) ||
      !all_finite(g->candidate_ridge.data(), blob::kMaxRidgeCandidates) ||
      !all_finite(g->candidate_rotation_deg.data(), blob::kMaxRidgeCandidates)) {
    return bad_value(&g->ridge, 0, "global model regulariser or validation figures not finite (or ridge <= 0)");
  }
  for (std::uint32_t i = g->candidate_count; i < blob::kMaxRidgeCandidates; ++i) {
    if (g->candidate_ridge[i] != 0.0f || g->candidate_rotation_deg[i] != 0.0f) {
      return bad_value(&g->candidate_ridge[i], i, "unused regulariser candidate not zero");
    }
  }
  if (!all_zero(g->reserved)) return bad_value(&g->reserved, 0, "reserved bytes not zero");
  SPARSECAP_VERIFY(verify_rows(SectionId::kGlobalProjection, g->feature_count, info_.feature_stride,
                               info_.feature_dimension, true, "global model frequency not finite"));
  SPARSECAP_VERIFY(verify_rows(SectionId::kGlobalPhases, 1, g->feature_count, g->feature_count, true,
                               "global model phase not finite"));
  SPARSECAP_VERIFY(verify_rows(SectionId::kGlobalCoefficients, std::uint64_t{g->feature_count} + 1, g->output_dimension,
                               g->output_dimension, true, "global model coefficient not finite"));
  const auto* joints = section_data<blob::GlobalModelJointRecord>(SectionId::kGlobalMeanPose);
  std::int32_t previous = 0;
  for (std::uint32_t i = 0; i < g->output_joint_count; ++i) {
    const blob::GlobalModelJointRecord& r = joints[i];
    if (r.joint <= previous || static_cast<std::uint32_t>(r.joint) >= info_.joint_count || r.reserved != 0) {
      return fail_at(Result::blob_bad_value, SectionId::kGlobalMeanPose, &r, static_cast<std::uint64_t>(previous + 1),
                     static_cast<std::uint64_t>(r.joint),
                     "output joint not increasing in 1..J-1, or reserved bytes set");
    }
    if (!unit_quaternion(r.rotation.data())) {
      return fail_at(Result::blob_bad_value, SectionId::kGlobalMeanPose, &r.rotation, 0, i,
                     "mean rotation not a unit quaternion");
    }
    previous = r.joint;
  }
  return Result::ok;
}

// RTGT: one record per source clip; names, finite scales and spreads, known flags, zero
// reserved bytes, and a source that was not retargeted says so (scale 1, spreads 0).
Result Verifier::verify_retargeting() {
  const SectionEntry* e = section(SectionId::kRetargeting);
  if (e == nullptr) return Result::ok;
  const auto* records = section_data<blob::RetargetRecord>(SectionId::kRetargeting);
  constexpr std::uint32_t kKnownFlags = blob::kRetargetFlagRetargeted | blob::kRetargetFlagThroughMap;
  for (std::uint64_t i = 0; i < e->element_count; ++i) {
    const blob::RetargetRecord& r = records[i];
    const auto bad = [&](const void* field, std::uint64_t found, const char* what) {
      return fail_at(Result::blob_bad_value, SectionId::kRetargeting, field, i, found, what);
    };
    if (!valid_name(r.name.data(), r.name.size(), 1)) {
      return bad(&r, i, "source name empty, unterminated or not zero-padded");
    }
    if (!is_finite(r.scale) || !(r.scale > 0.0f)) return bad(&r.scale, 0, "retarget scale not finite and positive");
    if (!is_finite(r.bone_spread) || !(r.bone_spread >= 0.0f) || !is_finite(r.bone_spread_scaled) ||
        !(r.bone_spread_scaled >= 0.0f)) {
      return bad(&r.bone_spread, 0, "bone-length spread not finite and >= 0");
    }
    if ((r.flags & ~kKnownFlags) != 0 || r.reserved0 != 0 || !all_zero(r.reserved)) {
      return bad(&r.flags, r.flags, "unknown retarget flags or reserved bytes set");
    }
    if (r.folded_root_joints > static_cast<std::uint32_t>(kMaxJoints)) {
      return bad(&r.folded_root_joints, r.folded_root_joints, "more folded root joints than kMaxJoints");
    }
    if ((r.flags & blob::kRetargetFlagRetargeted) == 0 && (r.flags != 0 || r.scale != 1.0f || r.bone_spread != 0.0f ||
                                                           r.bone_spread_scaled != 0.0f || r.folded_root_joints != 0)) {
      return bad(&r.flags, r.flags, "a source not retargeted with a scale, spread, map or folded joints");
    }
  }
  return Result::ok;
}

Result Verifier::run(detail::BlobLayout* out_layout) {
  SPARSECAP_VERIFY(verify_header());
  SPARSECAP_VERIFY(verify_table());
  SPARSECAP_VERIFY(verify_info());
  SPARSECAP_VERIFY(verify_shapes());
  SPARSECAP_VERIFY(verify_skeleton());
  SPARSECAP_VERIFY(verify_sensor_set());
  SPARSECAP_VERIFY(verify_projection());
  SPARSECAP_VERIFY(verify_permutation());
  SPARSECAP_VERIFY(verify_animated_joints());
  SPARSECAP_VERIFY(verify_clips());
  SPARSECAP_VERIFY(verify_calibration());
  SPARSECAP_VERIFY(verify_global_model());
  SPARSECAP_VERIFY(verify_retargeting());
  if (full()) {
    SPARSECAP_VERIFY(verify_rows(SectionId::kFeatures, info_.pose_count, info_.feature_stride, info_.feature_dimension,
                                 true, "feature not finite"));
    SPARSECAP_VERIFY(verify_reduced_points());
    SPARSECAP_VERIFY(verify_poses());
  }
  SPARSECAP_VERIFY(verify_tree());  // reads REDU for the split bounds when full

  detail::BlobLayout& v = *out_layout;
  v.base = base_;
  v.size = size_;
  v.level = level_;
  v.header = header_;
  v.sections = {table_, section_count_};
  v.unknown_sections = unknown_sections_;
  v.info = section_data<blob::DatabaseInfo>(SectionId::kInfo);
  v.joints = {section_data<blob::JointRecord>(SectionId::kSkeleton), info_.joint_count};
  v.sensor_set = section_data<blob::SensorSetRecord>(SectionId::kSensorSet);
  v.normalisation = section_data<float>(SectionId::kNormalisation);
  v.projection = section_data<float>(SectionId::kProjection);
  v.features = section_data<float>(SectionId::kFeatures);
  v.reduced = section_data<float>(SectionId::kReducedPoints);
  v.nodes = {section_data<blob::TreeNodeRecord>(SectionId::kTreeNodes), info_.node_count};
  v.permutation = {section_data<std::uint32_t>(SectionId::kPermutation), info_.pose_count};
  v.inverse_permutation = {section_data<std::uint32_t>(SectionId::kInversePermutation), info_.pose_count};
  v.animated = {section_data<blob::AnimatedJointRecord>(SectionId::kAnimatedJoints), info_.joint_count};
  v.poses = base_ + section(SectionId::kPoses)->offset;
  v.clips = {section_data<blob::ClipRecord>(SectionId::kClips), info_.clip_count};
  const SectionEntry* cali = section(SectionId::kCalibrationPose);
  v.calibration = cali == nullptr ? nullptr : base_ + cali->offset;
  if (const SectionEntry* calx = section(SectionId::kCalibrationPoses)) {
    v.more_calibration = base_ + calx->offset;
    v.more_calibration_count = static_cast<std::uint32_t>(calx->element_count);
  }
  if (const SectionEntry* rtgt = section(SectionId::kRetargeting)) {
    v.retargeting = {section_data<blob::RetargetRecord>(SectionId::kRetargeting),
                     static_cast<std::size_t>(rtgt->element_count)};
  }
  if (section(SectionId::kGlobalModel) != nullptr) {
    const auto* g = section_data<blob::GlobalModelRecord>(SectionId::kGlobalModel);
    v.global_model = {g,
                      section_data<float>(SectionId::kGlobalProjection),
                      section_data<float>(SectionId::kGlobalPhases),
                      section_data<float>(SectionId::kGlobalCoefficients),
                      {section_data<blob::GlobalModelJointRecord>(SectionId::kGlobalMeanPose), g->output_joint_count}};
  }
  return Result::ok;
}

#undef SPARSECAP_VERIFY

}  // namespace

Result verify_blob(std::span<const std::byte> bytes, BlobVerifyLevel level, BlobView* out_view,
                   BlobErrorDetail* out_error) {
  if (out_error != nullptr) *out_error = {};
  if (out_view == nullptr) {
    if (out_error != nullptr) *out_error = {Result::invalid_argument, 0, 0, 0, 0, "null output view"};
    return Result::invalid_argument;
  }
  *out_view = BlobView{};
  detail::BlobLayout layout;
  Verifier verifier(bytes, level, out_error);
  const Result result = verifier.run(&layout);
  if (succeeded(result)) *out_view = BlobView(layout);
  return result;
}

}  // namespace sparsecap
