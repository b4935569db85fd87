// On-disk layout of the motion database blob (docs/blob-format.md): plain fixed-width structs,
// little-endian, no pointers, every section 64-byte aligned. The builder (tools/blob) writes
// these records; the verifier (blob.h) checks every byte it relies on before a BlobView exists.
//
// Only trivially copyable records with explicit padding live here, and static_asserts pin every
// size and every offset the document names, so a compiler or a careless edit cannot move a
// field without the build failing.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <type_traits>

#include "sparsecap/core/limits.h"
#include "sparsecap/core/sensor_set.h"

namespace sparsecap::blob {

// ---- identity and versioning -----------------------------------------------------------------

/// First eight bytes of every blob.
inline constexpr std::array<char, 8> kMagic = {'S', 'P', 'C', 'A', 'P', 'D', 'B', '\0'};
/// Format major version: a reader accepts only its own major.
inline constexpr std::uint16_t kFormatMajor = 1;
/// Format minor version: a newer minor only adds optional sections or uses reserved fields; a
/// reader accepts it, reports the sections it does not know and ignores them.
inline constexpr std::uint16_t kFormatMinor = 3;
/// The minor that introduced CALX. A writer stamps the lowest minor that describes its blob, so a
/// blob without CALX stays 1.0 and 1.0 readers read it.
inline constexpr std::uint16_t kMinorWithCalibrationPoses = 1;
/// The minor that introduced the global pose model (GMOD, GPRJ, GPHS, GCOE, GMEA).
inline constexpr std::uint16_t kMinorWithGlobalModel = 2;
/// The minor that introduced the bake's retargeting record (RTGT) and the calibration T-pose
/// source (DatabaseInfo::flags bits 1-2). A writer stamps it when the blob has RTGT or a non-zero
/// source, so that 1.0-1.2 readers skip both instead of refusing the blob.
inline constexpr std::uint16_t kMinorWithRetargeting = 3;
/// Written as a native u32 by a little-endian writer: bytes 04 03 02 01 on disk.
inline constexpr std::uint32_t kEndianMarker = 0x01020304u;
/// Every section (and the section table) starts at a multiple of this many bytes, and the
/// buffer handed to the verifier must be aligned to it too.
inline constexpr std::uint32_t kSectionAlignment = 64;

// ---- compile-time bounds of the runtime ------------------------------------------------------

/// Most sections one blob may list.
inline constexpr std::uint32_t kMaxSections = 64;
/// Most coordinates the kd-tree splits on (PCA components plus the residual coordinate).
inline constexpr std::uint32_t kMaxTreeDimension = 32;
/// Deepest root-to-leaf path (in nodes, root included); sizes the search stacks.
inline constexpr std::uint32_t kMaxTreeDepth = 256;
/// Most points in one leaf.
inline constexpr std::uint32_t kMaxLeafSize = 256;
/// Most poses (indices are u32, and tree positions must fit an int32 too).
inline constexpr std::uint32_t kMaxPoseCount = 0x7fffffffu;
/// Most clips.
inline constexpr std::uint32_t kMaxClipCount = 1u << 20;
/// Rows of FEATURES and PROJECTION are padded with zeros to a multiple of this many floats.
inline constexpr std::uint32_t kFeatureStrideMultiple = 8;
/// Rows of REDUCED_POINTS are padded with zeros to a multiple of this many floats.
inline constexpr std::uint32_t kReducedStrideMultiple = 4;
/// Longest feature row, padding included.
inline constexpr std::uint32_t kMaxFeatureStride = 128;
/// Longest clip name, without the terminating zero.
inline constexpr int kMaxClipNameLength = 63;
/// Tolerance on | |q|^2 - 1 | of a stored quaternion.
inline constexpr float kUnitQuaternionTolerance = 1e-3f;
/// Tolerance on |<b_i, b_j> - delta_ij| of the stored PCA basis.
inline constexpr float kOrthonormalTolerance = 1e-3f;

static_assert(kMaxFeatureStride % kFeatureStrideMultiple == 0);

/// `value` rounded up to a multiple of `multiple` (> 0).
constexpr std::uint64_t round_up(std::uint64_t value, std::uint64_t multiple) {
  return (value + multiple - 1) / multiple * multiple;
}

/// Section identifiers: four ASCII characters read as a little-endian u32, so a hex dump shows
/// the name.
constexpr std::uint32_t fourcc(char a, char b, char c, char d) {
  return static_cast<std::uint32_t>(static_cast<unsigned char>(a)) |
         static_cast<std::uint32_t>(static_cast<unsigned char>(b)) << 8 |
         static_cast<std::uint32_t>(static_cast<unsigned char>(c)) << 16 |
         static_cast<std::uint32_t>(static_cast<unsigned char>(d)) << 24;
}

enum class SectionId : std::uint32_t {
  kInfo = fourcc('I', 'N', 'F', 'O'),                ///< DatabaseInfo: every count, once
  kSkeleton = fourcc('S', 'K', 'E', 'L'),            ///< JointRecord per joint
  kSensorSet = fourcc('S', 'E', 'N', 'S'),           ///< one SensorSetRecord
  kNormalisation = fourcc('N', 'O', 'R', 'M'),       ///< rows: mean, scale (feature_stride floats)
  kProjection = fourcc('P', 'R', 'O', 'J'),          ///< rows: centre, then d basis vectors
  kFeatures = fourcc('F', 'E', 'A', 'T'),            ///< N rows of feature_stride floats, tree order
  kReducedPoints = fourcc('R', 'E', 'D', 'U'),       ///< N rows of reduced_stride floats, tree order
  kTreeNodes = fourcc('T', 'R', 'E', 'E'),           ///< TreeNodeRecord, depth-first pre-order
  kPermutation = fourcc('P', 'E', 'R', 'M'),         ///< u32 per tree position: its pose index
  kInversePermutation = fourcc('I', 'P', 'R', 'M'),  ///< u32 per pose index: its tree position
  kAnimatedJoints = fourcc('A', 'N', 'I', 'M'),      ///< AnimatedJointRecord per joint
  kPoses = fourcc('P', 'O', 'S', 'E'),               ///< N pose records, pose order
  kClips = fourcc('C', 'L', 'I', 'P'),               ///< ClipRecord per clip
  kCalibrationPose = fourcc('C', 'A', 'L', 'I'),     ///< one full pose (optional)
  kCalibrationPoses = fourcc('C', 'A', 'L', 'X'),    ///< further calibration poses (1.1, optional)
  // The global pose model (1.2, optional; all five or none): kernel ridge regression on random
  // Fourier features, features -> joint rotations (docs/blob-format.md).
  kGlobalModel = fourcc('G', 'M', 'O', 'D'),         ///< one GlobalModelRecord
  kGlobalProjection = fourcc('G', 'P', 'R', 'J'),    ///< R rows of feature_stride floats: frequencies
  kGlobalPhases = fourcc('G', 'P', 'H', 'S'),        ///< R floats: phases, in [0, 2 pi]
  kGlobalCoefficients = fourcc('G', 'C', 'O', 'E'),  ///< R + 1 rows of output_dimension floats
  kGlobalMeanPose = fourcc('G', 'M', 'E', 'A'),      ///< GlobalModelJointRecord per output joint
  kRetargeting = fourcc('R', 'T', 'G', 'T'),         ///< RetargetRecord per source clip (1.3, optional)
};

/// Four-character name of a section id ("INFO"), or "????" for a non-printable id. Writes
/// into out (at least 5 chars) and returns it.
const char* section_name(std::uint32_t id, std::span<char, 5> out);

/// Most records of the CALX section.
inline constexpr std::uint32_t kMaxExtraCalibrationPoses = 16;

/// Most random features of the global model.
inline constexpr std::uint32_t kMaxGlobalFeatures = 8192;
/// Most regulariser candidates GMOD records.
inline constexpr std::uint32_t kMaxRidgeCandidates = 8;

/// Most records of the RTGT section (one per source clip of the bake).
inline constexpr std::uint32_t kMaxRetargetSources = 1u << 20;

/// Index of a section kind in kKnownSections, or -1.
int known_section_index(std::uint32_t id);

// ---- header and section table -------------------------------------------------------------

/// SectionEntry::flags bit: a reader that does not know the section must reject the blob.
inline constexpr std::uint16_t kSectionFlagRequired = 1u << 0;

/// DatabaseInfo::flags bit: the blob holds a CALI section.
inline constexpr std::uint32_t kInfoFlagHasCalibrationPose = 1u << 0;
/// DatabaseInfo::flags bits 1-2 (only with CALI): where the bake took CALI from, 0 a clip's
/// T-pose frame (every blob baked before these bits), 1 a given frame, 2 the skeleton's rest
/// pose, 3 a pose synthesised from the skeleton (tools/bake/calibration_tpose.h). Informative.
/// Format 1.3 (kMinorWithRetargeting); a reader also accepts them in a blob of an older minor,
/// as the builder wrote them for a while before stamping 1.3.
inline constexpr std::uint32_t kInfoCalibrationSourceShift = 1;
inline constexpr std::uint32_t kInfoFlagCalibrationSourceMask = 3u << kInfoCalibrationSourceShift;

/// The first 128 bytes of a blob.
struct FileHeader {
  std::array<char, 8> magic;              ///< kMagic
  std::uint16_t format_major;             ///< kFormatMajor
  std::uint16_t format_minor;             ///< kFormatMinor of the writer
  std::uint32_t endian_marker;            ///< kEndianMarker as a native little-endian u32
  std::uint8_t size_of_float;             ///< 4
  std::uint8_t size_of_index;             ///< 4 (u32 pose indices and tree positions)
  std::uint8_t size_of_header;            ///< 128
  std::uint8_t size_of_section_entry;     ///< 64
  std::uint32_t section_alignment;        ///< kSectionAlignment
  std::uint64_t file_size;                ///< total bytes, equal to the buffer's size
  std::uint64_t section_table_offset;     ///< multiple of kSectionAlignment, after the header
  std::uint32_t section_count;            ///< entries in the table, 1..kMaxSections
  std::uint32_t flags;                    ///< 0 in format 1.0
  std::uint64_t source_hash;              ///< hash of the sources the blob was baked from (docs)
  std::uint64_t section_table_checksum;   ///< blob_hash64 of the section table's bytes
  std::array<std::uint8_t, 56> reserved;  ///< zero in format 1.0
  std::uint64_t header_checksum;          ///< blob_hash64 of bytes [0, 120) of the file
};
static_assert(std::is_trivially_copyable_v<FileHeader> && std::is_standard_layout_v<FileHeader>);
static_assert(sizeof(FileHeader) == 128);
static_assert(offsetof(FileHeader, format_major) == 8);
static_assert(offsetof(FileHeader, endian_marker) == 12);
static_assert(offsetof(FileHeader, size_of_float) == 16);
static_assert(offsetof(FileHeader, section_alignment) == 20);
static_assert(offsetof(FileHeader, file_size) == 24);
static_assert(offsetof(FileHeader, section_table_offset) == 32);
static_assert(offsetof(FileHeader, section_count) == 40);
static_assert(offsetof(FileHeader, source_hash) == 48);
static_assert(offsetof(FileHeader, section_table_checksum) == 56);
static_assert(offsetof(FileHeader, reserved) == 64);
static_assert(offsetof(FileHeader, header_checksum) == 120);

/// One entry of the section table (64 bytes).
struct SectionEntry {
  std::uint32_t id;                       ///< SectionId (fourcc)
  std::uint16_t version;                  ///< layout version of this section kind: 1
  std::uint16_t flags;                    ///< kSectionFlagRequired, ...
  std::uint64_t offset;                   ///< from the start of the file, multiple of kSectionAlignment
  std::uint64_t size;                     ///< bytes, == element_count * element_size
  std::uint64_t element_count;            ///< records (or rows) in the section
  std::uint32_t element_size;             ///< bytes per record (or row)
  std::uint32_t reserved0;                ///< zero
  std::uint64_t checksum;                 ///< blob_hash64 of the section's size bytes
  std::array<std::uint8_t, 16> reserved;  ///< zero
};
static_assert(std::is_trivially_copyable_v<SectionEntry> && std::is_standard_layout_v<SectionEntry>);
static_assert(sizeof(SectionEntry) == 64);
static_assert(offsetof(SectionEntry, offset) == 8);
static_assert(offsetof(SectionEntry, size) == 16);
static_assert(offsetof(SectionEntry, element_count) == 24);
static_assert(offsetof(SectionEntry, element_size) == 32);
static_assert(offsetof(SectionEntry, checksum) == 40);

// ---- section records ---------------------------------------------------------------------------

/// INFO: the one place every count lives; every other section is checked against it.
struct DatabaseInfo {
  std::uint32_t pose_count;                                 ///< N
  std::uint32_t joint_count;                                ///< J, 1..kMaxJoints
  std::uint32_t animated_joint_count;                       ///< A, 0..J: joints whose rotation POSE stores
  std::uint32_t clip_count;                                 ///< C, >= 1
  std::uint32_t feature_dimension;                          ///< D, == the sensor set's feature_dimension()
  std::uint32_t feature_stride;                             ///< floats per FEATURES row: round_up(D, 8)
  std::uint32_t pca_dimension;                              ///< d, 1..kMaxTreeDimension - 1, <= D
  std::uint32_t tree_dimension;                             ///< m = d + 1 (the last coordinate is the residual norm)
  std::uint32_t reduced_stride;                             ///< floats per REDUCED_POINTS row: round_up(m, 4)
  std::uint32_t node_count;                                 ///< TREE records
  std::uint32_t leaf_count;                                 ///< leaves among them
  std::uint32_t tree_depth;                                 ///< nodes on the longest root-to-leaf path
  std::uint32_t max_leaf_size;                              ///< bound on points per leaf, <= kMaxLeafSize
  std::uint32_t flags;                                      ///< kInfoFlagHasCalibrationPose
  float explained_variance;                                 ///< fraction of the features' variance the PCA keeps
  float total_variance;                                     ///< trace of the features' covariance
  std::array<float, kMaxTreeDimension> component_variance;  ///< variance per kept component
  std::array<std::uint8_t, 64> reserved;                    ///< zero
};
static_assert(std::is_trivially_copyable_v<DatabaseInfo> && std::is_standard_layout_v<DatabaseInfo>);
static_assert(sizeof(DatabaseInfo) == 256);
static_assert(offsetof(DatabaseInfo, explained_variance) == 56);
static_assert(offsetof(DatabaseInfo, component_variance) == 64);

/// SKEL: one joint (96 bytes). Joints are in skeleton order, parents first.
struct JointRecord {
  std::array<char, kMaxJointNameLength + 1> name;  ///< zero-terminated, zero-padded
  std::int16_t parent;                             ///< -1 for joint 0, else < own index
  std::uint8_t has_end_site;                       ///< 0 or 1
  std::uint8_t reserved0;
  std::uint32_t reserved1;
  std::array<float, 3> rest_offset;      ///< metres, in the parent's frame
  std::array<float, 3> end_site_offset;  ///< metres, in the joint's frame; 0 if none
};
static_assert(std::is_trivially_copyable_v<JointRecord> && std::is_standard_layout_v<JointRecord>);
static_assert(sizeof(JointRecord) == 96);
static_assert(offsetof(JointRecord, parent) == 64);
static_assert(offsetof(JointRecord, rest_offset) == 72);
static_assert(offsetof(JointRecord, end_site_offset) == 84);

/// One sensor slot of SensorSetRecord (24 bytes).
struct SensorRecord {
  std::array<char, kMaxSensorNameLength + 1> name;  ///< zero-terminated, zero-padded
  std::int16_t joint;                               ///< skeleton joint, 0..J-1
  std::uint16_t reserved0;
  std::uint32_t reserved1;
};
static_assert(sizeof(SensorRecord) == 24);

/// SENS: the sensor set and the metric weights the features were computed with (192 bytes).
struct SensorSetRecord {
  std::uint32_t sensor_count;                    ///< 1..kMaxSensors
  std::uint32_t feature_dimension;               ///< == DatabaseInfo::feature_dimension
  std::array<float, kFeatureTermCount> weights;  ///< c_p, c_q, c_v, c_w, c_d, c_e
  std::array<float, 3> pelvis_forward_local;
  std::uint32_t reserved0;
  std::array<SensorRecord, kMaxSensors> sensors;  ///< unused slots zero
};
static_assert(std::is_trivially_copyable_v<SensorSetRecord> && std::is_standard_layout_v<SensorSetRecord>);
static_assert(sizeof(SensorSetRecord) == 192);
static_assert(offsetof(SensorSetRecord, weights) == 8);
static_assert(offsetof(SensorSetRecord, pelvis_forward_local) == 32);
static_assert(offsetof(SensorSetRecord, sensors) == 48);

/// TREE node kinds.
inline constexpr std::uint32_t kNodeInner = 0;
inline constexpr std::uint32_t kNodeLeaf = 1;

/// TREE: one kd-tree node (32 bytes), index-addressed, in depth-first pre-order: an inner
/// node's left child is the next record, its right child is right_child. Every node covers the
/// tree positions [begin, end) of REDUCED_POINTS / FEATURES / PERMUTATION.
struct TreeNodeRecord {
  std::uint32_t kind;         ///< kNodeInner or kNodeLeaf
  std::uint32_t split_dim;    ///< inner: coordinate in [0, m); leaf: 0
  std::uint32_t right_child;  ///< inner: index of the right child; leaf: 0
  std::uint32_t begin;        ///< first tree position covered
  std::uint32_t end;          ///< one past the last tree position covered
  float split_low;            ///< inner: largest split_dim coordinate in the left subtree
  float split_high;           ///< inner: smallest split_dim coordinate in the right subtree
  std::uint32_t reserved;     ///< zero
};
static_assert(std::is_trivially_copyable_v<TreeNodeRecord> && std::is_standard_layout_v<TreeNodeRecord>);
static_assert(sizeof(TreeNodeRecord) == 32);
static_assert(offsetof(TreeNodeRecord, split_low) == 20);

/// ANIM: one per skeleton joint (20 bytes).
struct AnimatedJointRecord {
  std::int16_t slot;                       ///< index among the animated joints, or -1 if constant
  std::uint16_t reserved;                  ///< zero
  std::array<float, 4> constant_rotation;  ///< w, x, y, z; unit; identity for animated joints
};
static_assert(std::is_trivially_copyable_v<AnimatedJointRecord>);
static_assert(sizeof(AnimatedJointRecord) == 20);

/// POSE records are root translation (3 floats, metres) then A quaternions (w, x, y, z): the
/// local rotations of the animated joints in slot order.
constexpr std::uint32_t pose_record_size(std::uint32_t animated_joint_count) {
  return 12u + 16u * animated_joint_count;
}
/// The CALI record: root translation (3 floats), one zero float, then J quaternions (w, x, y, z).
/// CALX holds 1..kMaxExtraCalibrationPoses more records of the same layout.
constexpr std::uint32_t calibration_record_size(std::uint32_t joint_count) { return 16u + 16u * joint_count; }

/// CLIP: one clip (96 bytes). Clips tile the poses: clip 0 starts at pose 0 and each clip
/// starts where the previous one ends.
struct ClipRecord {
  std::array<char, kMaxClipNameLength + 1> name;  ///< source name, zero-terminated
  std::uint32_t first_pose;                       ///< first pose index of the clip
  std::uint32_t pose_count;                       ///< >= 1
  float rate_hz;                                  ///< sample rate of the poses in the database, > 0
  std::uint32_t source_frame_offset;              ///< source file frame of the clip's first pose
  std::uint32_t flags;                            ///< builder-defined (e.g. mirrored); not interpreted
  std::array<std::uint32_t, 3> reserved;
};
static_assert(std::is_trivially_copyable_v<ClipRecord> && std::is_standard_layout_v<ClipRecord>);
static_assert(sizeof(ClipRecord) == 96);
static_assert(offsetof(ClipRecord, first_pose) == 64);

/// GMOD: the global pose model's shape, hyper-parameters and the validation figures they were
/// chosen by (256 bytes). With x the standardised feature vector (feature_stride floats, zero
/// padded), W the GPRJ rows, b the GPHS phases and C the GCOE rows:
///   z_r = cos(W_r . x + b_r),  y = C_R + sum_r z_r C_r  (output_dimension numbers),
/// and output joint i (GMEA record i) gets the local rotation mean_i * exp(y[3i .. 3i+2])
/// (rotation vector, radians). The sqrt(2 / R) of the random-feature map is folded into C.
struct GlobalModelRecord {
  std::uint32_t feature_count;                             ///< R random features, 1..kMaxGlobalFeatures
  std::uint32_t input_dimension;                           ///< == DatabaseInfo::feature_dimension
  std::uint32_t output_joint_count;                        ///< GMEA records, 1..joint_count - 1
  std::uint32_t output_dimension;                          ///< 3 * output_joint_count
  std::uint32_t training_count;                            ///< samples the final model was fitted on
  std::uint32_t validation_count;                          ///< held-out samples the regulariser was chosen on
  std::uint32_t seed;                                      ///< of the frequencies and phases
  std::uint32_t candidate_count;                           ///< regulariser candidates tried, 0..kMaxRidgeCandidates
  float bandwidth;                                         ///< Gaussian kernel sigma, standardised feature units, > 0
  float bandwidth_factor;                                  ///< sigma / the median pairwise feature distance, > 0
  float ridge;                                             ///< chosen lambda per training sample, > 0
  float validation_rotation_deg;                           ///< mean joint rotation error on validation at `ridge`
  std::array<float, kMaxRidgeCandidates> candidate_ridge;  ///< tried lambdas; unused 0
  std::array<float, kMaxRidgeCandidates> candidate_rotation_deg;  ///< their validation errors
  std::array<std::uint8_t, 144> reserved;                         ///< zero
};
static_assert(std::is_trivially_copyable_v<GlobalModelRecord> && std::is_standard_layout_v<GlobalModelRecord>);
static_assert(sizeof(GlobalModelRecord) == 256);
static_assert(offsetof(GlobalModelRecord, bandwidth) == 32);
static_assert(offsetof(GlobalModelRecord, candidate_ridge) == 48);
static_assert(offsetof(GlobalModelRecord, reserved) == 112);

/// GMEA: one output joint of the global model and its mean local rotation (20 bytes). Joints
/// strictly increasing, none the root.
struct GlobalModelJointRecord {
  std::int16_t joint;             ///< skeleton joint, 1..J-1
  std::uint16_t reserved;         ///< zero
  std::array<float, 4> rotation;  ///< w, x, y, z; unit
};
static_assert(std::is_trivially_copyable_v<GlobalModelJointRecord>);
static_assert(sizeof(GlobalModelJointRecord) == 20);

/// RetargetRecord::flags bit: the source's skeleton was not the database's (within 0.1 mm), so
/// its poses were retargeted; without it scale is 1, the spreads 0 and the other fields 0.
inline constexpr std::uint32_t kRetargetFlagRetargeted = 1u << 0;
/// RetargetRecord::flags bit: the source has another hierarchy and was mapped through the joint
/// map (docs/retargeting.md); only with kRetargetFlagRetargeted.
inline constexpr std::uint32_t kRetargetFlagThroughMap = 1u << 1;

/// RTGT: how the bake turned one source clip into poses of the database skeleton (96 bytes), one
/// record per source clip in bake order (docs/retargeting.md). Informative: nothing at run time
/// reads it; `sparsecap-tool inspect` prints it.
struct RetargetRecord {
  std::array<char, kMaxClipNameLength + 1> name;  ///< source name (its last 63 bytes), non-empty, zero-padded
  float scale;                                    ///< root translation scale (leg-length ratio), finite, > 0
  float bone_spread;                      ///< largest relative bone-length difference from the database skeleton, >= 0
  float bone_spread_scaled;               ///< the same after scaling the source by `scale`, >= 0
  std::uint32_t flags;                    ///< kRetargetFlagRetargeted, kRetargetFlagThroughMap
  std::uint16_t folded_root_joints;       ///< single-child joints above the root folded into it, <= kMaxJoints
  std::uint16_t reserved0;                ///< zero
  std::array<std::uint32_t, 3> reserved;  ///< zero
};
static_assert(std::is_trivially_copyable_v<RetargetRecord> && std::is_standard_layout_v<RetargetRecord>);
static_assert(sizeof(RetargetRecord) == 96);
static_assert(offsetof(RetargetRecord, scale) == 64);
static_assert(offsetof(RetargetRecord, flags) == 76);
static_assert(offsetof(RetargetRecord, folded_root_joints) == 80);

// ---- the section kinds ---------------------------------------------------------------------

/// Which blobs hold a section kind.
enum class SectionPresence : std::uint8_t {
  kAlways = 0,       ///< every blob
  kOptional = 1,     ///< when the database has it (CALI; CALX, which needs CALI; RTGT)
  kGlobalModel = 2,  ///< the global pose model: a blob holds all of these or none
};

/// What a section's element count follows from (DatabaseInfo's counts, GMOD's, or the table).
enum class SectionCount : std::uint8_t {
  kOne = 0,
  kTwo = 1,
  kJoints = 2,                 ///< J
  kPoses = 3,                  ///< N
  kPcaPlusOne = 4,             ///< d + 1
  kTreeNodes = 5,              ///< DatabaseInfo::node_count
  kClips = 6,                  ///< C
  kGlobalFeatures = 7,         ///< R (GlobalModelRecord::feature_count)
  kGlobalFeaturesPlusOne = 8,  ///< R + 1
  kGlobalOutputJoints = 9,     ///< GlobalModelRecord::output_joint_count
  kListed = 10,                ///< as the section table lists it, 1..kMaxExtraCalibrationPoses (CALX)
  kListedSources = 11,         ///< as the section table lists it, 1..kMaxRetargetSources (RTGT)
};

/// What a section's element size follows from.
enum class SectionElement : std::uint8_t {
  kRecord = 0,             ///< SectionKind::record_size bytes
  kFeatureRow = 1,         ///< feature_stride floats
  kReducedRow = 2,         ///< reduced_stride floats
  kPoseRecord = 3,         ///< pose_record_size(A)
  kCalibrationRecord = 4,  ///< calibration_record_size(J)
  kOutputRow = 5,          ///< GlobalModelRecord::output_dimension floats
};

/// One section kind of this format version: the one description the builder writes from and the
/// verifier checks against.
struct SectionKind {
  SectionId id;
  std::uint16_t minor;  ///< the format minor that introduced it
  SectionPresence presence;
  /// The builder sets kSectionFlagRequired: a reader that does not know the kind must reject
  /// the blob. Off only for the global model, an extra method an older reader may skip, and RTGT,
  /// which is informative.
  bool required_flag;
  /// A bulk array (one row per pose): its checksum and values are checked at the full level only.
  bool bulk;
  SectionCount count;
  SectionElement element;
  std::uint32_t record_size;  ///< bytes per element for SectionElement::kRecord, else 0
};

/// Every section kind of this format version, in the order the builder writes them.
inline constexpr std::array<SectionKind, 21> kSectionKinds = {{
    // id                            minor                        presence                       flag   bulk   count
    // element                              record size
    {SectionId::kInfo, 0, SectionPresence::kAlways, true, false, SectionCount::kOne, SectionElement::kRecord,
     sizeof(DatabaseInfo)},
    {SectionId::kSkeleton, 0, SectionPresence::kAlways, true, false, SectionCount::kJoints, SectionElement::kRecord,
     sizeof(JointRecord)},
    {SectionId::kSensorSet, 0, SectionPresence::kAlways, true, false, SectionCount::kOne, SectionElement::kRecord,
     sizeof(SensorSetRecord)},
    {SectionId::kNormalisation, 0, SectionPresence::kAlways, true, false, SectionCount::kTwo,
     SectionElement::kFeatureRow, 0},
    {SectionId::kProjection, 0, SectionPresence::kAlways, true, false, SectionCount::kPcaPlusOne,
     SectionElement::kFeatureRow, 0},
    {SectionId::kTreeNodes, 0, SectionPresence::kAlways, true, false, SectionCount::kTreeNodes, SectionElement::kRecord,
     sizeof(TreeNodeRecord)},
    {SectionId::kPermutation, 0, SectionPresence::kAlways, true, false, SectionCount::kPoses, SectionElement::kRecord,
     sizeof(std::uint32_t)},
    {SectionId::kInversePermutation, 0, SectionPresence::kAlways, true, false, SectionCount::kPoses,
     SectionElement::kRecord, sizeof(std::uint32_t)},
    {SectionId::kAnimatedJoints, 0, SectionPresence::kAlways, true, false, SectionCount::kJoints,
     SectionElement::kRecord, sizeof(AnimatedJointRecord)},
    {SectionId::kClips, 0, SectionPresence::kAlways, true, false, SectionCount::kClips, SectionElement::kRecord,
     sizeof(ClipRecord)},
    {SectionId::kCalibrationPose, 0, SectionPresence::kOptional, true, false, SectionCount::kOne,
     SectionElement::kCalibrationRecord, 0},
    {SectionId::kCalibrationPoses, kMinorWithCalibrationPoses, SectionPresence::kOptional, true, false,
     SectionCount::kListed, SectionElement::kCalibrationRecord, 0},
    {SectionId::kGlobalModel, kMinorWithGlobalModel, SectionPresence::kGlobalModel, false, false, SectionCount::kOne,
     SectionElement::kRecord, sizeof(GlobalModelRecord)},
    {SectionId::kGlobalProjection, kMinorWithGlobalModel, SectionPresence::kGlobalModel, false, false,
     SectionCount::kGlobalFeatures, SectionElement::kFeatureRow, 0},
    {SectionId::kGlobalPhases, kMinorWithGlobalModel, SectionPresence::kGlobalModel, false, false,
     SectionCount::kGlobalFeatures, SectionElement::kRecord, sizeof(float)},
    {SectionId::kGlobalCoefficients, kMinorWithGlobalModel, SectionPresence::kGlobalModel, false, false,
     SectionCount::kGlobalFeaturesPlusOne, SectionElement::kOutputRow, 0},
    {SectionId::kGlobalMeanPose, kMinorWithGlobalModel, SectionPresence::kGlobalModel, false, false,
     SectionCount::kGlobalOutputJoints, SectionElement::kRecord, sizeof(GlobalModelJointRecord)},
    {SectionId::kRetargeting, kMinorWithRetargeting, SectionPresence::kOptional, false, false,
     SectionCount::kListedSources, SectionElement::kRecord, sizeof(RetargetRecord)},
    {SectionId::kReducedPoints, 0, SectionPresence::kAlways, true, true, SectionCount::kPoses,
     SectionElement::kReducedRow, 0},
    {SectionId::kFeatures, 0, SectionPresence::kAlways, true, true, SectionCount::kPoses, SectionElement::kFeatureRow,
     0},
    {SectionId::kPoses, 0, SectionPresence::kAlways, true, true, SectionCount::kPoses, SectionElement::kPoseRecord, 0},
}};

/// Number of section kinds this reader knows.
inline constexpr int kKnownSectionCount = static_cast<int>(kSectionKinds.size());

/// Every section kind of this format version (kSectionKinds' ids), in the order the builder
/// writes them.
inline constexpr std::array<SectionId, kKnownSectionCount> kKnownSections = [] {
  std::array<SectionId, kKnownSectionCount> ids{};
  for (std::size_t i = 0; i < ids.size(); ++i) ids[i] = kSectionKinds[i].id;
  return ids;
}();

/// The sections of the global pose model (SectionPresence::kGlobalModel): a blob holds all of
/// them or none.
inline constexpr std::array<SectionId, 5> kGlobalModelSections = [] {
  std::array<SectionId, 5> ids{};
  std::size_t n = 0;
  for (const SectionKind& k : kSectionKinds) {
    if (k.presence == SectionPresence::kGlobalModel) ids[n++] = k.id;
  }
  return ids;
}();

/// The description of a known section kind; nullptr for an unknown id.
constexpr const SectionKind* section_kind(std::uint32_t id) {
  for (const SectionKind& k : kSectionKinds) {
    if (static_cast<std::uint32_t>(k.id) == id) return &k;
  }
  return nullptr;
}

/// The numbers the sections' shapes follow from: DatabaseInfo's and (with the global model)
/// GlobalModelRecord's, and CALX's and RTGT's listed counts.
struct SectionCounts {
  std::uint64_t joint_count = 0, pose_count = 0, animated_joint_count = 0, clip_count = 0;
  std::uint64_t feature_stride = 0, pca_dimension = 0, reduced_stride = 0, node_count = 0;
  std::uint64_t global_feature_count = 0, global_output_joint_count = 0, global_output_dimension = 0;
  std::uint64_t listed_count = 0;         ///< SectionCount::kListed
  std::uint64_t listed_source_count = 0;  ///< SectionCount::kListedSources
};

/// Element count and element size of one section.
struct SectionShape {
  std::uint64_t element_count = 0;
  std::uint64_t element_size = 0;
};

/// The shape a section of this kind has for these counts.
constexpr SectionShape section_shape(const SectionKind& kind, const SectionCounts& c) {
  SectionShape s;
  switch (kind.count) {
    case SectionCount::kOne: s.element_count = 1; break;
    case SectionCount::kTwo: s.element_count = 2; break;
    case SectionCount::kJoints: s.element_count = c.joint_count; break;
    case SectionCount::kPoses: s.element_count = c.pose_count; break;
    case SectionCount::kPcaPlusOne: s.element_count = c.pca_dimension + 1; break;
    case SectionCount::kTreeNodes: s.element_count = c.node_count; break;
    case SectionCount::kClips: s.element_count = c.clip_count; break;
    case SectionCount::kGlobalFeatures: s.element_count = c.global_feature_count; break;
    case SectionCount::kGlobalFeaturesPlusOne: s.element_count = c.global_feature_count + 1; break;
    case SectionCount::kGlobalOutputJoints: s.element_count = c.global_output_joint_count; break;
    case SectionCount::kListed: s.element_count = c.listed_count; break;
    case SectionCount::kListedSources: s.element_count = c.listed_source_count; break;
  }
  switch (kind.element) {
    case SectionElement::kRecord: s.element_size = kind.record_size; break;
    case SectionElement::kFeatureRow: s.element_size = c.feature_stride * sizeof(float); break;
    case SectionElement::kReducedRow: s.element_size = c.reduced_stride * sizeof(float); break;
    case SectionElement::kPoseRecord:
      s.element_size = pose_record_size(static_cast<std::uint32_t>(c.animated_joint_count));
      break;
    case SectionElement::kCalibrationRecord:
      s.element_size = calibration_record_size(static_cast<std::uint32_t>(c.joint_count));
      break;
    case SectionElement::kOutputRow: s.element_size = c.global_output_dimension * sizeof(float); break;
  }
  return s;
}

// ---- hashing ---------------------------------------------------------------------------------

/// XXH64 (the 64-bit xxHash of Yann Collet, Debian's libxxhash-dev) of bytes with the given
/// seed: the checksum of
/// the header, the section table and every section (seed 0), and the suggested source hash.
/// Reads the bytes as little-endian u64/u32 words regardless of their alignment.
std::uint64_t blob_hash64(std::span<const std::byte> bytes, std::uint64_t seed = 0);

/// Streaming form of blob_hash64: update() any number of times, digest() gives the hash of the
/// concatenation. No allocation: xxHash's state lives in the object.
class Hash64Stream {
 public:
  /// Room for XXH64_state_t (88 bytes in xxHash 0.8; checked where it is used).
  static constexpr std::size_t kStateBytes = 96;
  static constexpr std::size_t kStateAlign = 8;

  explicit Hash64Stream(std::uint64_t seed = 0);
  void update(std::span<const std::byte> bytes);
  std::uint64_t digest() const;

 private:
  alignas(kStateAlign) std::array<std::byte, kStateBytes> state_{};
};

}  // namespace sparsecap::blob
