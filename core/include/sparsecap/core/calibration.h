// Calibration (paper eq. 1 made physical): from tracker readings of a performer holding the
// database's T-pose, the map from each tracker to its joint in the model frame, at database
// size. docs/conventions.md ("Calibration and the tracker frame") gives the frames and the
// equations; in short:
//
//   T_model_tracker = (R_y(psi) * A^T, b)     one shared rigid map, performer size, Y up
//   s                                          one shared scale, performer size / database size
//   T_sensor_joint[i]                          per sensor, the mounting offset (performer metres)
//
// and a live reading T_tracker_sensor of sensor i becomes the joint pose
//   T = T_model_tracker * T_tracker_sensor * T_sensor_joint[i],  position / s,  rotation as is.
//
// A single T-pose cannot tell a mounting offset from the shared map: moving, turning or
// scaling the shared map and changing every offset to match explains the same readings
// exactly (5 unobservable degrees of freedom: yaw, 3-D translation, scale). The job fixes them
// by the most probable choice: the shared map for which the offsets are smallest, weighted by
// how large mounting offsets typically are (CalibrationOptions). What remains of a sensor's
// true offset after that choice is a calibration error no single T-pose can remove; it is of
// the order of (typical offset) / sqrt(sensor count).
//
// An optional second hold fixes the scale: the performer first stands with the arms down, then
// raises them rigidly into the T-pose. Each hand sensor's turn between the two holds, with its
// two positions, gives the centre of the swing, the shoulder joint, up to a line along the swing
// axis (no mounting offset enters it). The shoulders then enter the fit as two more points of
// known joint and no offset, measured to about 1 cm instead of a sensor's 3-6 cm, which pins the
// scale (chiefly by the shoulders' height above the mark, or their width when the frame is
// fitted). docs/conventions.md ("The arms-down hold") gives the equations.
//
// Everything here is allocation-free, never throws, and returns Result.
#pragma once

#include <array>
#include <span>

#include "sparsecap/core/limits.h"
#include "sparsecap/core/math.h"
#include "sparsecap/core/pose.h"
#include "sparsecap/core/result.h"
#include "sparsecap/core/sensor_features.h"
#include "sparsecap/core/sensor_set.h"
#include "sparsecap/core/skeleton.h"
#include "sparsecap/core/tracker_sample.h"

namespace sparsecap {

struct SensorFrame;  // reconstructor.h

/// The calibration's input: per sensor of the set, the mean tracker-frame pose over a window in
/// which the performer held the T-pose still, and how still each sensor was.
///
/// Stillness is judged on the smoothed signal, not on raw samples: a centred moving average over
/// smoothing_s (0.2 s by default) removes white noise and hand tremor (8-12 Hz) but keeps the
/// slow drift of a body that moves. The spreads below are of that smoothed signal; the noise
/// is what the average removed, and sets how much of the spread the noise alone explains
/// (StillnessLimits).
struct TPoseSamples {
  int sensor_count = 0;
  /// Mean position and sign-consistent mean orientation of each sensor; tracked is true when the
  /// sensor was tracked in every step of the window.
  std::array<TrackerSample, kMaxSensors> mean{};
  /// Largest distance of the smoothed position from the mean position, metres.
  std::array<float, kMaxSensors> position_spread_m{};
  /// Largest angle of the smoothed orientation from the mean orientation, radians.
  std::array<float, kMaxSensors> rotation_spread_rad{};
  /// RMS per axis of the raw positions about the smoothed ones, metres, and RMS angle of the raw
  /// orientations from the smoothed ones, radians (0 without smoothing).
  std::array<float, kMaxSensors> position_noise_m{};
  std::array<float, kMaxSensors> rotation_noise_rad{};
  /// Mean number of samples in one smoothing window (1 without smoothing).
  float smoothing_samples = 1.0f;
  int step_count = 0;
  double start_time_s = 0.0;
  double end_time_s = 0.0;
};

/// How still is still. A person holding a pose is never motionless: postural sway moves the
/// pelvis by up to about 1.5 cm and the hands by up to 3 cm at 0.1-1 Hz, and a tracker adds
/// white noise. A sensor is still over a window when its smoothed spread is within
///   sway + noise_factor * noise / sqrt(smoothing_samples)
/// (position: sway = hand_sway_m for the sensors named "lhand" and "rhand", body_sway_m for the
/// others, noise = TPoseSamples::position_noise_m; rotation: sway_rad and rotation_noise_rad),
/// and its noise itself is within max_position_noise_m and max_rotation_noise_rad (beyond them
/// the sensor shakes or the tracker is failing). The sway limits are the sway a 1 Hz sway of
/// the largest accepted amplitude gives over a window (smoothed: x 0.94), with a margin; motion
/// that slow and that small in a T-pose is a hold for every purpose here.
struct StillnessLimits {
  float body_sway_m = 0.025f;
  float hand_sway_m = 0.045f;
  float sway_rad = degrees_to_radians(4.0f);
  float noise_factor = 4.0f;
  float max_position_noise_m = 0.02f;
  float max_rotation_noise_rad = degrees_to_radians(6.0f);
  /// Centred moving average of the smoothed signal, seconds; 0: raw samples.
  double smoothing_s = 0.2;
};

/// The limits of StillnessLimits for sensor `sensor` of window w, metres and radians.
float position_spread_limit(const StillnessLimits& limits, const TPoseSamples& w, int sensor, bool is_hand);
float rotation_spread_limit(const StillnessLimits& limits, const TPoseSamples& w, int sensor);

/// Averages the frames first then second (two spans so that a ring buffer's two halves can be
/// passed without copying; either may be empty) into *out: mean positions, orientations
/// averaged after flipping each into the hemisphere of the sensor's first sample, then
/// normalised, and the spreads and noise of TPoseSamples with a centred moving average over
/// smoothing_s seconds (0: spreads of the raw samples, noise 0). Every frame must hold
/// sensor_count samples, in time order.
/// invalid_argument for sensor_count outside [1, kMaxSensors], no frames, a frame with a
/// different sensor_count, a negative or non-finite smoothing_s, or a null out; ok otherwise
/// (untracked samples make that sensor's mean untracked; they are left out of its mean).
Result average_tpose_frames(std::span<const TrackerFrame> first, std::span<const TrackerFrame> second, int sensor_count,
                            TPoseSamples* out, double smoothing_s = 0.0);

/// The result of a calibration: the shared map, the shared scale and the mounting offsets.
struct Calibration {
  int sensor_count = 0;
  /// T_model_tracker at performer size: rotation R_y(facing_yaw_rad) * A^T with A =
  /// is900_from_model_axes(), translation b. Model frame: Y up, metres.
  Transform model_from_tracker{};
  /// psi: the yaw (about model +Y) applied after the axis change.
  float facing_yaw_rad = 0.0f;
  /// s: performer size / database size. Model positions at database size are positions at
  /// performer size divided by s (about the model origin, which lies on the floor).
  float scale = 1.0f;
  /// Per sensor, T_sensor_joint: the joint's pose in the sensor's own frame (the mounting
  /// offset, inverted); translation in metres at performer size.
  std::array<Transform, kMaxSensors> sensor_from_joint{};

  /// The joint pose of a reading of sensor i, in the model frame at database size: what the
  /// feature job takes. i must lie in [0, sensor_count).
  SensorSample apply(int sensor, const TrackerSample& sample) const;
  /// The calibrated-frame step of `run` and `replay`: a whole tracker frame as the
  /// reconstructor takes it. Every sample of frame (frame.sensor_count of them) through
  /// apply(i, sample), frame.time_s kept, bit i of out->tracked set for a tracked sample; the
  /// samples past frame.sensor_count are reset. No allocation, no throw.
  /// invalid_argument for a null out or a frame.sensor_count outside [0, kMaxSensors] (out
  /// untouched); ok otherwise.
  Result apply(const TrackerFrame& frame, SensorFrame* out) const;
  /// Inverse of apply: the tracker reading a sensor would give with its joint at this
  /// database-size model pose (tracked = true).
  TrackerSample tracker_sample_from_joint(int sensor, const SensorSample& joint) const;
  /// A database-size model pose as the performer would hold it: the same frame (Y up, origin
  /// on the floor), positions times s, rotations unchanged. For output in performer size.
  Transform performer_from_database(const Transform& database_pose) const;
  /// A whole database-size pose as the performer holds it, in the room's metres: every local
  /// translation (the root's path and the bone offsets) times s, rotations unchanged. With a
  /// skeleton scaled by s (Skeleton::scale) this is the room-true output of takes and streams.
  void to_performer_size(Pose* pose) const;
  /// A database-size model pose in the tracker's reference frame at performer size:
  /// T_tracker_model * performer_from_database(database_pose).
  Transform tracker_from_database(const Transform& database_pose) const;
};

/// Maps a whole time step through a calibration (ozz-style job).
struct CalibrationApplyJob {
  const Calibration* calibration = nullptr;
  /// One reading per sensor, set order.
  std::span<const TrackerSample> samples;
  /// Output, at least calibration->sensor_count samples, database size, model frame. An
  /// untracked reading is mapped like any other; the caller keeps the tracked flags.
  std::span<SensorSample> out_samples;

  /// True when the calibration is set with 1..kMaxSensors sensors and both spans hold that many.
  bool validate() const;
  /// Fills out_samples; invalid_argument when validate() is false.
  Result run() const;
};

/// Priors and conventions of the fit.
struct CalibrationOptions {
  /// Typical size of a mounting offset: RMS length of its translation (metres) and RMS angle of
  /// its rotation (radians), as vectors; the fit weighs each axis with a third of their
  /// variance (an isotropic prior: 4.5 cm RMS is 2.6 cm per axis). They weigh the sensors'
  /// orientations against their positions when the facing yaw is chosen, and the offsets
  /// against the pivots and the held arms. Defaults: offsets of 3-6 cm and 5-15 degrees.
  float offset_translation_rms_m = 0.045f;
  float offset_rotation_rms_rad = degrees_to_radians(10.4f);
  /// > 0: the performer's scale is known (e.g. measured height / database height) and not fitted.
  float known_scale = 0.0f;
  /// Scale used when the sensors do not span enough of the body to measure it (one sensor, or
  /// sensors all within 0.1 m of their centroid in the database T-pose) and none is known.
  float fallback_scale = 1.0f;
  /// Shift the database T-pose vertically so that its lowest joint or End Site lies at
  /// floor_height_m (the cmu-daz frame-0 T-poses are not all on the floor: in
  /// 135/martial_05.bvh it lies 0.29 m below). false: use the T-pose as stored.
  bool place_tpose_on_floor = true;
  float floor_height_m = 0.0f;
  /// Shift the database T-pose horizontally so that its root lies above the model origin (the
  /// mark of a CalibrationFrame). Changes nothing when the frame is fitted.
  bool center_tpose_horizontally = false;
  /// Typical error of a shoulder pivot measured from the arms-down hold (CalibrationJob::
  /// arms_down), metres, RMS length as a vector like offset_translation_rms_m: weighs the
  /// pivots against the sensors. It covers what a real performer adds to a rigid swing: a
  /// shrug, a bent elbow.
  float pivot_rms_m = 0.01f;
  /// The arms-down swing also shows which way the body faces: each arm rises sideways, about
  /// the body's forward axis. The horizontal angle between a swing's measured axis and the
  /// database T-pose's forward axis enters J with this RMS (radians: how far a performer's
  /// swing strays from the frontal plane); 0 leaves the axes out. Both arms enter, so a swing
  /// that strays the same way on both sides (both arms raised a little forward of the frontal
  /// plane turns the two axes opposite ways) cancels in the facing; only the difference between
  /// the arms remains, hence 1.2 degrees and not the 4-5 a single arm strays (it weighs the
  /// axes against the offsets' rotation prior, 6 degrees per axis). With it the facing from an
  /// arms-down hold is within 0.5 degrees of the body's on every conformance recording that has
  /// one (docs/results.md).
  float swing_axis_rms_rad = degrees_to_radians(1.2f);
  /// The performer's own T-pose: nobody holds the database's exactly. Per arm, the fit
  /// estimates how far the upper arm hangs below the database T-pose (about the body's forward
  /// axis, at the shoulder) and how far the elbow bends forward (about the vertical, at the
  /// elbow), each with this prior RMS (radians), together with the shared map. (A hand turned
  /// about the forearm moves no sensor position: the hold cannot tell it from the mounting
  /// rotation, which takes it.) The arm's joints are found from the hand sensors
  /// ("lhand", "rhand": the joint, its parent the elbow, its grandparent the shoulder). 0 holds
  /// the database T-pose exactly. This is the narrow hypothesis: a performer who holds close
  /// to the database's T-pose.
  float own_tpose_rms_rad = degrees_to_radians(3.0f);
  /// The wide hypothesis, for a performer whose T-pose is farther off the database's (up to 15
  /// degrees and more: arms low, elbows bent): the same estimate with this prior RMS. The job
  /// keeps the hypothesis of higher posterior probability (J plus the prior's normalisation,
  /// 2 log sigma per estimated angle), or the one that passes its quality checks when only one
  /// does: a mixture prior, narrow near the database's T-pose and wide beyond it, because a
  /// single prior either drags a real performer's own pose towards the database's (the offsets
  /// take the rest and the scale follows) or invents one for a performer who holds it exactly.
  /// Ignored when not larger than own_tpose_rms_rad, or when that is 0.
  float own_tpose_wide_rms_rad = degrees_to_radians(12.0f);
};

/// Pass/fail limits of CalibrationQuality.
struct CalibrationThresholds {
  /// Stillness over the averaged window, every sensor (and the arms-down hold's).
  StillnessLimits stillness{};
  /// Plausible body scales.
  float min_scale = 0.6f;
  float max_scale = 1.6f;
  /// Largest (max - min) / s of the scales implied by single sensor pairs.
  float max_scale_spread = 0.25f;
  /// Largest fitted mounting offset: beyond these the performer was not in the database's
  /// T-pose (or a tracker sits on the wrong joint).
  float max_offset_translation_m = 0.15f;
  float max_offset_rotation_rad = degrees_to_radians(35.0f);
  /// The arms-down hold is used only when each arm swung at least this far between the holds,
  /// the hand's displacement along the swing axis (zero for a rigid swing about a fixed
  /// shoulder) stays within max_pivot_axis_residual_m, and every other sensor (the torso and
  /// legs) moved at most max_torso_motion_m and turned at most max_torso_turn_rad. Otherwise
  /// the calibration goes on from the T-pose alone and CalibrationQuality::arms_down_note says
  /// why.
  float min_arm_swing_rad = degrees_to_radians(40.0f);
  float max_pivot_axis_residual_m = 0.03f;
  float max_torso_motion_m = 0.03f;
  float max_torso_turn_rad = degrees_to_radians(4.0f);
  /// ...and, when the scale is fitted, the scale with the pivots lies within this share of the
  /// scale from the T-pose alone (which is good to about 1.5 %, 3.5 % at worst with 3-6 cm
  /// offsets): bent elbows or a shrug in the swing move the pivots and show here.
  float max_pivot_scale_disagreement = 0.03f;
};

/// How good a calibration is. The fitted offsets double as the residual of the T-pose
/// geometry: offsets far beyond a few centimetres and degrees mean the held pose was not the
/// database's T-pose.
struct CalibrationQuality {
  /// Stillness of the window: the worst sensor's spreads (TPoseSamples).
  float position_spread_m = 0.0f;
  float rotation_spread_rad = 0.0f;
  /// Scales implied by single sensor pairs, |p_i - p_j| / |P_i - P_j| over pairs at least
  /// 0.3 m apart in the database T-pose: their number and (max - min) / s (0 with < 2 pairs).
  int scale_pairs = 0;
  float scale_spread = 0.0f;
  /// Fitted mounting offsets: RMS and largest translation (metres, performer size) and angle.
  float rms_offset_translation_m = 0.0f;
  float max_offset_translation_m = 0.0f;
  float rms_offset_rotation_rad = 0.0f;
  float max_offset_rotation_rad = 0.0f;
  /// sum_i |t_i|^2 / sigma_t^2 + angle_i^2 / sigma_r^2 over the fitted offsets, with the
  /// CalibrationOptions priors: how well the database T-pose explains the hold (smaller is
  /// better; compares calibrations against different candidate T-poses).
  float offset_cost = 0.0f;
  /// Shoulder pivots measured from the arms-down hold and used in the fit: 0 (no usable hold,
  /// see arms_down_note), 1 or 2. With pivots, offset_cost also holds their residuals
  /// (r^T (I - a a^T) r / pivot_rms_m^2, a the swing axis).
  int arm_pivots = 0;
  /// Of the pivots used: the smallest swing angle and the largest displacement of a hand along
  /// its swing axis (how far the swing was from a rigid turn about the shoulder).
  float min_arm_swing_rad = 0.0f;
  float pivot_axis_residual_m = 0.0f;
  /// The performer's own T-pose as the fit estimated it (CalibrationOptions::
  /// own_tpose_rms_rad), per side (0 left, 1 right): the upper arm below the database T-pose,
  /// and the elbow bent forward, radians (0 without a hand sensor).
  std::array<float, 2> arm_lowered_rad{};
  std::array<float, 2> elbow_bent_rad{};
  /// Why an arms-down hold that was passed is not used, as a static string ("" when it is used
  /// or none was passed); never null. Not a failure: the T-pose alone still calibrates.
  const char* arms_down_note = "";
  /// True when every value is within CalibrationThresholds.
  bool passed = false;
  /// The first failed check as a static string ("" when passed); never null.
  const char* failure = "";
  /// Of that check: the sensor it measured (set index; -1 for the whole body), the value
  /// measured and the limit it broke, in failure_unit ("cm", "deg" or "%": a scale in per cent;
  /// never null). 0, 0, "" when passed.
  int failure_sensor = -1;
  float failure_value = 0.0f;
  float failure_limit = 0.0f;
  const char* failure_unit = "";
  /// The sensors of max_offset_translation_m and max_offset_rotation_rad (-1 before the fit).
  int max_offset_translation_sensor = -1;
  int max_offset_rotation_sensor = -1;
};

/// The shared part of a calibration, when it is known rather than fitted: a studio that
/// surveyed a calibration mark on its floor (where, in the tracker frame, the performer stands
/// for the T-pose and which way they face) and possibly measured its performer. psi and b as in
/// Calibration::model_from_tracker = (R_y(psi) A^T, b): b maps the mark to the model origin.
/// With CalibrationOptions::center_tpose_horizontally the database T-pose's root stands above
/// that origin, which is what "the performer holds the T-pose on the mark" means.
struct CalibrationFrame {
  float facing_yaw_rad = 0.0f;
  Vec3 translation = Vec3::Zero();
  /// > 0: known. 0: fitted with psi and b fixed, s = sum (y_i + b).P_i / sum |P_i|^2 (or
  /// CalibrationOptions::known_scale when that is set).
  float scale = 1.0f;
};

/// Calibrates from T-pose samples (and, optionally, an arms-down hold before them).
///
/// With P_i, Q_i the position and orientation of sensor i's joint in the database T-pose
/// (forward kinematics of calibration_pose, optionally placed on the floor), p_i, q_i the
/// mean tracker readings, A = is900_from_model_axes() and y_i(psi) = R_y(psi) A^T p_i, the
/// job minimises over psi, b and s
///   J = sum_i |y_i + b - s P_i|^2 / sigma_t^2 + angle(R_y(psi) A^T q_i, Q_i)^2 / sigma_r^2
///     + sum_k (c_k + b - s S_k)^T (I - a_k a_k^T) (c_k + b - s S_k) / sigma_p^2
/// (the last sum over the shoulder pivots c_k = R_y(psi) A^T (tracker pivot), S_k the database
/// shoulder, a_k the swing axis in the model frame; empty without an arms-down hold; b and s
/// in closed form for each psi, psi by a 1-degree scan refined by golden section),
/// then sets sensor_from_joint[i] = (T_model_tracker * T_tracker_sensor_i)^-1 * (Q_i, s P_i).
struct CalibrationJob {
  const Skeleton* skeleton = nullptr;
  /// The database's calibration T-pose (BlobView::load_calibration_pose), not the rest pose.
  const Pose* calibration_pose = nullptr;
  const SensorSet* sensor_set = nullptr;
  const TPoseSamples* tpose = nullptr;
  CalibrationOptions options{};
  CalibrationThresholds thresholds{};
  /// When set, psi and b are taken from here instead of being fitted, and s too unless its
  /// scale is 0 (CalibrationFrame).
  const CalibrationFrame* fixed_frame = nullptr;
  Calibration* out_calibration = nullptr;
  /// Optional.
  CalibrationQuality* out_quality = nullptr;
  /// Optional: the same sensors averaged over a still hold with the arms down, before the
  /// T-pose (the hands are the sensors named "lhand" and "rhand"; each one's shoulder is its
  /// joint's grandparent, lHand -> lForeArm -> lShldr). When its checks (CalibrationThresholds)
  /// pass, the shoulder pivots join the fit; when they fail, it is ignored and
  /// CalibrationQuality::arms_down_note says why. Its sensor count must match tpose's.
  const TPoseSamples* arms_down = nullptr;

  /// True when every input is set, the skeleton and pose agree, the set has 1..kMaxSensors
  /// sensors on existing joints, tpose has one tracked, finite mean per sensor, the options are
  /// positive and finite, and out_calibration is set.
  bool validate() const;
  /// Fills *out_calibration (and *out_quality). ok when the fit succeeded, whether or not the
  /// quality passed (read out_quality->passed); invalid_argument when validate() is false or
  /// the fit gave a non-finite or non-positive scale.
  Result run() const;
};

}  // namespace sparsecap
