// Conformance recordings (shared/recordings/README.md): tracker CSVs of shared clips made by a
// simulator that is not the product's. Each is calibrated with the product's defaults (the
// free protocol: nothing about the room is given), reconstructed, and scored against its clip
// in the room frame, as that README prescribes: motion step k against clip frame
// 10 + round(k * gt_fps / 60), after one rigid alignment in the horizontal plane (the yaw that
// maps the reconstructed root path onto the clip's, or the mean pelvis-heading difference when
// the root travels less than 0.2 m RMS, and the mean root offset). Nothing is rescaled: the
// reconstruction is placed in the room's metres (the database skeleton times the fitted body
// scale). Host-side; allocates, throws std::runtime_error naming the file on bad input.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "sparsecap/core/blob.h"
#include "sparsecap/core/tpose_detector.h"
#include "sparsecap/eval/evaluate.h"

namespace sparsecap::eval {

/// One row of recordings.tsv.
struct ConformanceRecording {
  std::filesystem::path file;          ///< the CSV, resolved against the TSV's folder
  std::string name;                    ///< the file's stem
  std::filesystem::path clip;          ///< the ground-truth BVH, resolved against ../mocap
  std::string clip_path;               ///< as written (e.g. cmu-daz/135/martial_03.bvh)
  std::filesystem::path mocap_folder;  ///< where clip_path is relative to (its clips.tsv gives the units)
  double gt_fps = 0.0;
  double motion_start_s = 0.0;
  std::string conditions;  ///< noise, sway, own T-pose and arms-down columns, for the table
};

/// Reads recordings.tsv (tab-separated, header row with at least file, gt_clip, gt_fps,
/// motion_start_s). Clips are looked up in mocap_folder (default: ../mocap beside the TSV's
/// folder). Throws std::runtime_error "FILE:LINE: reason" on a missing column or a bad value.
std::vector<ConformanceRecording> read_conformance_recordings(const std::filesystem::path& tsv,
                                                              const std::filesystem::path& mocap_folder = {});

/// The error of one end effector (a hand or ankle joint) over a recording's scored steps, after
/// the alignment: the position error e = predicted - truth, its RMS and mean length, and its
/// mean expressed in the true joint's own frame (R_joint^T e). With the limb pinned to its
/// sensor, e is the error of the sensor's mounting offset turned by the joint: a mean in the
/// joint frame close to the RMS says the error is a constant offset error (calibration), a
/// small one says it varies (reconstruction). Centimetres.
struct EndEffectorBias {
  std::string joint;
  double rms_cm = 0.0;
  double mean_length_cm = 0.0;
  Vec3 mean_in_joint_cm = Vec3::Zero();
};

/// What one recording gave.
struct RecordingResult {
  std::string name;
  std::string conditions;
  bool calibrated = false;
  std::string error;  ///< why it did not calibrate or reconstruct ("" when it did)
  double calibrated_at_s = 0.0;
  float scale = 0.0f;
  int arm_pivots = 0;
  float rms_offset_cm = 0.0f;
  /// The alignment found (degrees) and the angle between the yaw fitted to the root path and
  /// the one fitted to the pelvis heading (degrees; 0 when the root travelled too little to
  /// have a path).
  double align_yaw_deg = 0.0;
  double path_heading_deg = 0.0;
  bool aligned_by_path = false;
  std::vector<EvalRow> rows;  ///< one per method
  /// Per end effector, for the first method of rows (the product's when run with the defaults).
  std::vector<EndEffectorBias> end_effector_bias;
};

/// Calibrates (detector options as given: the defaults are the product's) and reconstructs
/// one recording with every method of options (options.base, as for run_evaluation), and
/// scores each. A recording that does not calibrate is returned with calibrated = false and
/// the detector's best rejection in error; it does not throw.
RecordingResult evaluate_recording(const BlobView& blob, const ConformanceRecording& recording,
                                   const EvalRunOptions& options, const TPoseDetectorOptions& detector = {});

/// Prints the per-recording table (calibration and scores) and the pooled row per method.
void print_recording_table(const std::vector<RecordingResult>& results, std::FILE* out);

/// Prints RecordingResult::end_effector_bias of every calibrated recording as a table.
void print_end_effector_bias(const std::vector<RecordingResult>& results, std::FILE* out);

}  // namespace sparsecap::eval
