// The per-frame reconstruction pipeline (paper sections 5.1-5.3, docs/method.md): calibrated
// sensor samples in, a full-body pose out, every frame, without heap allocation after init().
//
//   0. optional input filter: a constant-velocity Kalman filter per tracked sensor
//   1. sensor history: each sensor's own ring of recent samples; a sensor that stops tracking
//      is bridged by constant-velocity prediction for up to bridge_s seconds, then dropped
//   2. features: SensorFeatureJob on the live sensors, history sampled at t - dt, t - 2 dt
//      (dt = 1 / database rate, so derivatives match the database's)
//   3. kNN: the blob's kd-tree when every sensor of the blob is live, otherwise an exact scan
//      over the live sensors' feature dimensions (BruteForceKnnJob with a mask)
//   4. local model: the k neighbours plus the previous frame's (duplicates removed); inputs are
//      position + quaternion of each live sensor's joint in the heading frame, outputs the
//      local rotations of the animated joints (root excluded), sign-aligned to the nearest
//      neighbour; LocalRegressionJob predicts the live query
//   5. pose: quaternions renormalised; the root (pelvis joint) takes the pelvis sensor's
//      position and rotation. A set whose sensor 0 is not on the root (the right hand alone)
//      places the predicted pose so that sensor 0's joint lies at its sensor, turned to the
//      sensor's heading; the root keeps the base pose's tilt
//   6. temporal filter of eq. 6
//   7. analytic two-bone IK so hands and ankles meet their sensors in position and rotation
// Baselines (ReconstructionMethod) reuse the same stages. Everything is in the calibrated model
// frame at database size (Calibration maps tracker samples there and back).
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <span>

#include "sparsecap/core/blob.h"
#include "sparsecap/core/knn.h"
#include "sparsecap/core/local_regression.h"
#include "sparsecap/core/pose.h"
#include "sparsecap/core/sensor_features.h"
#include "sparsecap/core/sensor_filter.h"
#include "sparsecap/core/temporal_filter.h"
#include "sparsecap/core/two_bone_ik.h"

namespace sparsecap {

/// The method of one run: the paper's and the baselines of docs/evaluation.
enum class ReconstructionMethod : std::uint8_t {
  kIkOnly = 0,           ///< the database T-pose, root from the pelvis sensor, limbs by IK
  kNearest = 1,          ///< the nearest database pose
  kBlend = 2,            ///< weighted blend of the neighbours
  kLocalLinear = 3,      ///< local linear (PCA) regression on the neighbours
  kKernelCca = 4,        ///< local kernel CCA regression (the paper)
  kGlobalKernelCca = 5,  ///< one kernel CCA fitted at init on an even subsample of the database
  /// The blob's global pose model (kernel ridge regression on random Fourier features, baked
  /// offline; format 1.2): no neighbour search, cost independent of the database's size. With
  /// a sensor lost it falls back to kKernelCca on the live sensors for those frames.
  kGlobalKernelRidge = 6,
};

/// Short name: "ik", "nn", "blend", "linear", "kcca", "kcca-global", "krr"; never null.
const char* method_name(ReconstructionMethod method);
/// The method with this short name; false when there is none.
bool parse_method(const char* name, ReconstructionMethod* out_method);

/// Where the IK puts a limb's elbow or knee around the shoulder-hand (hip-ankle) axis.
enum class LimbSwivel : std::uint8_t {
  /// Where the pose before IK has it (the model's prediction; the T-pose for kIkOnly).
  kKeepPose = 0,
  /// On the side the database typically has it for the end sensor's pose: the knee goes where
  /// the foot points. Learnt at init() from the blob's poses: with a pelvis sensor, a linear
  /// model (ridge least squares) of the mid joint's side in the end joint's frame from the end
  /// joint's rotation and position in the pelvis's frame; without one, the mean side in the end
  /// joint's frame.
  kFromEndSensor = 1,
};

/// A method's limb swivel weights when the config leaves them negative.
struct MethodSwivelWeight {
  float leg = 1.0f;
  float arm = 1.0f;
};
MethodSwivelWeight method_swivel_weight(ReconstructionMethod method);

/// Every parameter of the pipeline, with its default.
struct ReconstructorConfig {
  ReconstructionMethod method = ReconstructionMethod::kKernelCca;
  /// Neighbours per frame, 1..kMaxNeighbours.
  int k = 8;
  /// Add the previous frame's neighbours to the training set (the paper's first smoothing).
  bool include_previous_neighbours = true;
  /// Local model parameters; its method field is set from `method`.
  LocalRegressionConfig regression{};
  /// kd-tree approximation (KnnSearchJob::epsilon, max_leaves); 0 = exact.
  float knn_epsilon = 0.0f;
  /// 256 leaves by default: a bounded search (1M poses, kcca, k = 8: frame p99 40 ms exact, 0.2 ms
  /// with it) as accurate as exact on the dev split (docs/results.md, "Frame time").
  std::uint32_t knn_max_leaves = 256;
  bool temporal_filter = true;
  TemporalFilterOptions filter{};
  bool ik = true;
  TwoBoneIkOptions ik_options{};
  /// Swivel of the limbs whose end sensor lies below the pelvis in the T-pose (legs) and of the
  /// others (arms). From the end sensor by default: on martial_04 (5 sensors, unseen subject)
  /// it took IK only from 39.1 to 15.1 degrees and KCCA from 14.9 to 12.2 (docs/results.md).
  LimbSwivel leg_swivel = LimbSwivel::kFromEndSensor;
  LimbSwivel arm_swivel = LimbSwivel::kFromEndSensor;
  /// With kFromEndSensor: how far the knee (elbow) side goes from where the pose before IK has
  /// it toward the sensor's side, in [0, 1] (1: the sensor's side; the two sides are blended
  /// as unit directions perpendicular to the root-target axis), or negative for the method's
  /// own default (method_swivel_weight()). kIkOnly always uses 1 (its pose before IK is the T-pose,
  /// which knows nothing). The defaults were chosen on both validation splits cut from the
  /// database (docs/results.md, within- and cross-subject): local methods 1 for both (KCCA
  /// 1.77 cm / 5.9 degrees and 4.60 / 13.1 with arms at 0.25 -> 1.75 / 5.9 and 4.33 / 10.7); krr
  /// 0.5 for both (from its own knees and elbows, 0: 1.59 / 5.7 and 3.65 / 12.9 -> 1.57 / 5.4 and
  /// 3.54 / 11.5).
  float leg_swivel_weight = -1.0f;
  float arm_swivel_weight = -1.0f;
  /// Sensors of the blob's set this setup uses (bit i = sensor i); sensor 0 (the pelvis, or the
  /// reference sensor of a set without one) is required.
  std::uint32_t enabled_sensors = 0xffffffffu;
  /// A sensor that stops tracking is predicted for at most this long, then left out.
  float bridge_s = 0.25f;
  /// Feature history spacing; 0 = 1 / the database rate.
  float feature_dt_s = 0.0f;
  /// Filter each tracked sensor (SensorFilter) before features and IK: less jitter for a
  /// little lag (docs/results.md). false: the paper's pipeline, raw samples.
  bool input_filter = false;
  SensorFilterOptions input_filter_options{};
  /// kGlobalKernelRidge: also look up the nearest database pose (k = 1, an approximate search
  /// visiting at most confidence_max_leaves leaves) for ReconstructedFrame::nearest_distance_sq.
  bool confidence_search = true;
  std::uint32_t confidence_max_leaves = 8;
  /// Blend toward IK only when the database is far from the performer: the body joints' rotations
  /// go from the model's (nearest_distance_sq <= far_start) to the T-pose's (>= far_end) before
  /// IK, and the limb swivel weights toward IK only's 1 by the same share, so that the far end
  /// is IK only's pose. far_end <= far_start: off.
  float far_start = 0.0f;
  float far_end = 0.0f;
  bool far_blend_enabled() const { return far_end > far_start; }
  /// Torso lean from the hand sensors (every method but kIkOnly, with a pelvis sensor): after the
  /// root is placed, the torso turns about its lowest joint (the child of the root on the way to
  /// the arms) by the rotation that best carries the model's hands onto the live hand sensors
  /// (weighted least squares, Kabsch), shrunk toward no turn by a prior of torso_align_prior x the
  /// summed squared pivot-shoulder distances; then by the rotation that moves each shoulder toward
  /// its hand sensor by as much as the hand lies beyond the arm's reach (prior torso_reach_prior).
  /// Each turn is at most torso_max_turn_deg and, far from the database, shrinks with the far
  /// blend's share (so its far end stays IK only's pose). A negative prior turns that step off.
  /// The model's torso is its weakest part on an unseen performer: the regression predicts a
  /// spine posture from other performers' (docs/results.md, cmu-iclone cross-subject, "Why 005
  /// lost"); its arms relative to the torso hold up better. Defaults chosen there (align 2: the
  /// weakest prior that leaves every dev split cell no worse).
  float torso_align_prior = 2.0f;
  float torso_reach_prior = 0.02f;
  float torso_max_turn_deg = 20.0f;

  /// True when every field lies in its documented range.
  bool validate() const;
};

/// The product's pipeline for a blob (docs/results.md): krr with the input filter when the blob
/// holds the global pose model, else the paper's kcca with the input filter; every other field
/// at its default.
ReconstructorConfig product_config(const BlobView& blob);

/// One time step of calibrated input: per sensor of the blob's set (in its order), the joint's
/// pose in the model frame at database size, and whether the tracker reported it.
struct SensorFrame {
  double time_s = 0.0;
  std::array<SensorSample, kMaxSensors> samples{};
  std::uint32_t tracked = 0;  ///< bit i: sensor i is tracked in this step
};

/// Time spent in each stage of the last step, microseconds.
struct StageTimes {
  float features_us = 0, knn_us = 0, model_us = 0, pose_us = 0, filter_us = 0, ik_us = 0, total_us = 0;
};

/// One output frame.
struct ReconstructedFrame {
  Pose pose;
  std::uint32_t live = 0;       ///< sensors used this frame (tracked or bridged)
  std::uint32_t predicted = 0;  ///< sensors bridged by prediction this frame
  std::uint32_t lost = 0;       ///< enabled sensors left out (gap longer than bridge_s)
  int neighbours = 0;           ///< training samples of the local model
  /// Squared feature distance of the nearest database pose over the live sensors (a
  /// confidence signal: small is familiar); infinity for kIkOnly.
  float nearest_distance_sq = 0.0f;
  bool regression_fell_back = false;
  StageTimes times{};
};

/// The pipeline. init() allocates everything once; step() never allocates.
class Reconstructor {
 public:
  Reconstructor();
  ~Reconstructor();
  Reconstructor(const Reconstructor&) = delete;
  Reconstructor& operator=(const Reconstructor&) = delete;

  /// Binds a verified blob (which must outlive this object) and a config, and allocates the
  /// scratch; the only call that allocates. invalid_argument for an invalid config or blob,
  /// capacity_exceeded when the regression output would exceed kMaxRegressionOutput. kIkOnly
  /// starts from the blob's calibration T-pose, or the rest pose when the blob has none.
  Result init(const BlobView& blob, const ReconstructorConfig& config);
  /// Forgets the history (a new take).
  void reset();
  /// Reconstructs one frame. invalid_argument before init() or when sensor 0 (the pelvis) has
  /// never been tracked; ok otherwise. Never allocates.
  Result step(const SensorFrame& frame, ReconstructedFrame* out);

  const Skeleton& skeleton() const;
  const SensorSet& sensor_set() const;
  const ReconstructorConfig& config() const;

 private:
  struct State;
  std::unique_ptr<State> state_;
};

}  // namespace sparsecap
