// The database bake: BVH (or ASF/AMC) clips in, a verified-format blob out (docs/blob-format.md).
// Reads every source, converts it to the database skeleton's poses, drops the converter's
// T-pose and blend-in frames and corrupt (head-flipped) frames, resamples to the database rate,
// optionally mirrors, computes the heading-frame sensor features of every pose, standardises
// them with database statistics and hands everything to the blob builder.
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "sparsecap/bake/calibration_tpose.h"
#include "sparsecap/bake/global_model_fit.h"
#include "sparsecap/core/sensor_set.h"
#include "sparsecap/tools/blob_builder.h"
#include "sparsecap/tools/clip_manifest.h"

namespace sparsecap::bake {

/// A bake failure; the message names the clip and the reason.
class BakeError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// One input clip.
struct BakeSource {
  /// Name stored in the blob's clip table (the manifest path, or the file name).
  std::string name;
  std::filesystem::path file;
  /// Real frame rate; 0 means trust the file header.
  double fps = 0.0;
  /// File frame 0 is a T-pose: it becomes the calibration reference (the first one seen) and
  /// file frames [0, blend_in_frames] are not searchable poses.
  bool frame0_is_tpose = false;
  /// Metres per file unit of a BVH file (an AMC clip uses its ASF's `:units length`).
  float metres_per_unit = 0.01f;
  /// An AMC clip's ASF skeleton; empty: found by CMU's naming (tools/asf_amc.h
  /// find_asf_for_amc). Unused for BVH files.
  std::filesystem::path asf_file;
};

/// Sources from a manifest: rows whose path matches any include glob (all rows when there is
/// none) and no exclude glob (fnmatch, '*' also matches '/'). Fails (BakeError) when nothing
/// matches.
std::vector<BakeSource> select_sources(const tools::ClipManifest& manifest, const std::vector<std::string>& includes,
                                       const std::vector<std::string>& excludes);

/// The names of the presets: "cmu-daz", "cmu-iclone", "cmu-hahne".
std::vector<std::string> sensor_preset_names();

/// Builds the sensor set for a skeleton. preset: one of sensor_preset_names(), or empty to pick
/// the preset whose joints the skeleton has. sensors: empty for the preset's five (pelvis,
/// lhand, rhand, lankle, rankle); otherwise entries "name" (a sensor of the preset, which also
/// knows "head") or "name=joint". The pelvis sensor must come first. Fails (BakeError) on an
/// unknown preset, sensor or joint.
SensorSet make_sensor_set(const Skeleton& skeleton, const std::string& preset, const std::vector<std::string>& sensors,
                          const MetricWeights& weights);

/// The limb joints of the sensor preset that fits the skeleton (pelvis, hands, ankles and head of
/// cmu-daz, cmu-iclone or cmu-hahne); joints of an incomplete fit are kNoJoint.
LimbJoints preset_limbs(const Skeleton& skeleton);

struct BakeOptions {
  /// The canonical skeleton every clip is retargeted onto (retarget.h): "" the first clip's,
  /// "mean" the mean of the clips' (all of the first clip's hierarchy), or a BVH file's.
  std::string skeleton;
  /// How clips of another hierarchy correspond to the canonical one: "" none (they are
  /// refused), "builtin" (the shared families' maps), or a joint map file (retarget.h).
  std::string joint_map;
  /// "FILE.bvh:FRAME": the calibration T-pose is that frame, retargeted onto the canonical
  /// skeleton (over the clips' frame-0 T-poses). Empty: the clips' frame-0 T-poses, else the
  /// canonical skeleton's rest pose when it is a T-pose, else a synthesised one.
  std::string tpose_from;
  std::string preset;
  std::vector<std::string> sensors;
  MetricWeights weights{};
  double rate_hz = 60.0;
  /// Playback speeds each clip is resampled at (1 = as captured); more speeds, more poses.
  std::vector<double> speeds{1.0};
  /// Also add every clip mirrored left/right.
  bool mirror = false;
  /// Frames after a frame-0 T-pose that blend into the capture (mocap/README.md: 1 to 9).
  int blend_in_frames = 9;
  /// Frames whose local head rotation exceeds this are corrupt and dropped (degrees).
  float max_head_rotation_deg = 120.0f;
  /// > 0: keep an even subsample of this many poses (every max_poses-th of the whole database,
  /// so each clip keeps its share; a clip left with none is dropped). The features are computed
  /// on the full clips first, so a kept pose has the same derivatives as without the cap. More
  /// than the database holds keeps everything. BakeReport::clips count the poses before the cut.
  std::size_t max_poses = 0;
  tools::BlobBuildOptions build{};
  /// Also fit the global pose model (format 1.2 sections) with these options.
  bool fit_global_model = false;
  GlobalModelFitOptions global_model{};
  /// Called after each source with (sources done, sources total, poses so far); may be empty.
  std::function<void(std::size_t, std::size_t, std::size_t)> progress;
};

struct BakeClipReport {
  std::string name;
  int source_frames = 0;
  int dropped_head_frames = 0;
  std::size_t poses = 0;
  /// Retargeting (retarget.h): false when the clip's skeleton is the canonical one (within
  /// 0.1 mm); then scale is 1 and the spreads 0.
  bool retargeted = false;
  bool through_map = false;
  int folded_root_joints = 0;
  float scale = 1.0f;
  float bone_spread = 0.0f, bone_spread_scaled = 0.0f;
};

struct BakeReport {
  std::vector<BakeClipReport> clips;
  std::size_t poses = 0;
  int feature_dimension = 0;
  int dropped_head_frames = 0;
  bool have_calibration_pose = false;
  /// Where CALI came from.
  TPoseSource calibration_source = TPoseSource::kClipFrame;
  /// The canonical skeleton: "the first clip's (NAME)", "the mean of N clips", or the file.
  std::string canonical_skeleton;
  /// Distinct T-poses kept (the first as CALI, the others in CALX).
  int calibration_poses = 0;
  double seconds_read = 0.0;
  double seconds_features = 0.0;
  /// The global model's figures (zero when it was not fitted) and its fit time.
  blob::GlobalModelRecord global_model{};
  double seconds_global_model = 0.0;
  tools::BlobBuildReport build{};
  /// "CLIP: note" for every clip read with a note (a take whose Frames: count disagrees with
  /// its complete frame lines is read by its lines, docs/run.md).
  std::vector<std::string> warnings;
};

/// Bakes the sources into blob bytes, every clip retargeted onto the canonical skeleton
/// (retarget.h); BakeError naming the clip on an unreadable or malformed file, a clip whose
/// hierarchy differs from the canonical one without a joint map relating them (naming the first
/// joint that differs), an unreadable --skeleton, --joint-map or --tpose-from, or nothing left
/// to bake.
tools::BlobBytes bake_database(const std::vector<BakeSource>& sources, const BakeOptions& options,
                               BakeReport* out_report = nullptr);

}  // namespace sparsecap::bake
