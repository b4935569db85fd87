// The sensor simulator of docs/evaluation.md ("Simulated sensors"): what trackers strapped on a
// performer would report while the performer plays a ground-truth clip, as a recording in the
// tracker's reference frame, plus the ground truth the system never sees (for tests only).
//
// Per sensor: the joint's pose by forward kinematics of the (scaled) clip, composed with a
// mounting offset fixed for the clip, mapped into the tracker frame, with white noise per
// sample and optional dropouts. The performer first holds a T-pose, then blends into the motion;
// optionally the T-pose hold is preceded by a hold with both arms lowered and the raise from it.
// Every random number comes from SimulationOptions::seed (random.h: reproducible across
// standard libraries and targets); callers print the seed so a run can be repeated.
//
// Host-side: allocates, throws std::invalid_argument on bad input.
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <span>
#include <vector>

#include "sparsecap/core/calibration.h"
#include "sparsecap/core/limits.h"
#include "sparsecap/core/math.h"
#include "sparsecap/core/pose.h"
#include "sparsecap/core/sensor_set.h"
#include "sparsecap/core/skeleton.h"
#include "sparsecap/sim/recording.h"

namespace sparsecap::sim {

/// Where the tracker's reference frame lies in the room (the model frame of the clip): a yaw
/// about the model's +Y and an offset, both in model axes, applied before the fixed axis change:
///   T_tracker_model = (is900_from_model_axes(), 0) * (R_y(yaw_rad), offset_m).
struct RoomPlacement {
  float yaw_rad = 0.0f;
  Vec3 offset_m = Vec3::Zero();
};

/// T_tracker_model of a placement.
Transform tracker_from_model(const RoomPlacement& room);

/// The calibration frame of a placement's mark, T_model_tracker: psi = -yaw_rad and
/// b = -R_y(-yaw_rad) offset_m; scale 0 (fitted) unless a known scale is given.
CalibrationFrame mark_frame(const RoomPlacement& room, float known_scale = 0.0f);

struct SimulationOptions {
  std::uint64_t seed = 1;
  /// Mounting offsets: translation of uniform length in [offset_min_m, offset_max_m] along a
  /// uniform random direction, in the joint's frame; rotation of uniform angle in
  /// [offset_min_rad, offset_max_rad] about a uniform random axis. false: none.
  bool mounting_offsets = true;
  float offset_min_m = 0.03f;
  float offset_max_m = 0.06f;
  float offset_min_rad = degrees_to_radians(5.0f);
  float offset_max_rad = degrees_to_radians(15.0f);
  /// White noise per sample: RMS length of the 3-D position error (each axis Gaussian with
  /// sigma = position_noise_m / sqrt(3)) and RMS angle of the orientation error (a rotation
  /// vector with per-axis sigma rotation_noise_rad / sqrt(3), applied in the tracker frame).
  float position_noise_m = 0.003f;
  float rotation_noise_rad = degrees_to_radians(0.5f);
  /// true: position_noise_m is the sigma of each axis (the conformance recordings' convention,
  /// sqrt(3) times more in total) rather than the RMS length.
  bool noise_per_axis = false;
  /// The realistic performer (a person who holds still is never motionless). In the holds
  /// (the arms-down hold, the raise and the T-pose hold; faded out over the blend into the
  /// motion):
  /// - postural sway: a smooth horizontal drift of the readings, sway_m at sway_hz[0] along the
  ///   model's x and at sway_hz[1] along its z (random phases), x 1 at the pelvis and every
  ///   sensor that is neither a hand nor an ankle, x 2 at the hands ("lhand", "rhand"), x 0.2
  ///   at the ankles ("lankle", "rankle");
  /// - hand tremor: a sinusoid of amplitude tremor_m at tremor_hz along a random axis per hand.
  float sway_m = 0.0f;
  std::array<double, 2> sway_hz{0.31, 0.23};
  float tremor_m = 0.0f;
  double tremor_hz = 9.0;
  /// The performer's own T-pose: in the T-pose hold (and the arms-down hold, which is lowered
  /// from it) each upper arm hangs a uniform 0.5-1 x own_tpose_rad below the held T-pose (about
  /// the body's forward axis at the shoulder), each elbow bends forward by 0.5-1 x as much and
  /// each hand turns about the forearm by +-(0.5-1) x as much, per side. 0: the T-pose as given.
  float own_tpose_rad = 0.0f;
  /// The performer is a scaled copy of the clip: every skeleton offset and every local
  /// translation of the poses (the root's included) times body_scale (evaluation: 0.9 or 1.1).
  float body_scale = 1.0f;
  /// true: yaw uniform in [-pi, pi) and a horizontal offset uniform in
  /// [-room_half_extent_m, room_half_extent_m] per axis; false: `room` as given.
  bool random_room = true;
  float room_half_extent_m = 2.0f;
  RoomPlacement room{};
  /// true: the performer holds the T-pose on the room's calibration mark: the whole clip is
  /// moved so that the held pose's root stands above the model origin, its lowest point on the
  /// floor (y = 0), before body_scale. The mark's placement in the tracker frame is `room`
  /// (or the random room), which a studio surveys: mark_frame() gives it to the calibration.
  bool tpose_on_mark = false;
  /// T-pose hold at the start, seconds (evaluation: at least 1 s); 0: no hold, the recording
  /// starts with the motion.
  double tpose_hold_s = 1.5;
  /// After the hold, a smoothstep blend of every local rotation and translation from the T-pose
  /// into the first motion frame, seconds.
  double transition_s = 0.5;
  /// Arms-down hold before the T-pose hold, seconds; 0: none (the recording is then exactly what
  /// it is without these three options); ignored when tpose_hold_s is 0. The pose held is the
  /// T-pose with each arm whose hand sensor the set has ("lhand", "rhand") turned rigidly about
  /// its shoulder (the hand joint's grandparent) by arms_down_angle_rad so that the hand goes
  /// down: only the shoulder's local rotation changes, elbow and wrist keep theirs. With the
  /// hold, the readings from the T-pose hold on are those of the run without it (same noise,
  /// dropouts at the same times in the motion), only later by the arms-down steps.
  double arms_down_hold_s = 0.0;
  /// After the arms-down hold, the raise into the T-pose: a smoothstep blend like transition_s,
  /// seconds.
  double arms_down_transition_s = 0.5;
  /// How far each arm is lowered from the held T-pose, radians; must be finite and in (0, pi).
  float arms_down_angle_rad = degrees_to_radians(75.0f);
  /// A swing that is not quite rigid: in the arms-down pose each arm's collar (the shoulder's
  /// parent) and elbow (the hand joint's parent) are also turned by a uniform angle in
  /// [0, arms_down_wobble_rad] about a uniform random axis (its own random stream). 0: rigid.
  float arms_down_wobble_rad = 0.0f;
  /// Dropout bursts per minute in the motion, after the holds and blends (0: none). Bursts do
  /// not overlap; each hides one uniformly chosen sensor for a uniform duration in
  /// [dropout_min_s, dropout_max_s]; gaps between bursts are exponential. A hidden sensor's
  /// rows carry tracked = 0 and its last tracked reading.
  double dropouts_per_minute = 0.0;
  double dropout_min_s = 0.1;
  double dropout_max_s = 2.0;
};

/// What the system never sees.
struct SimulationTruth {
  std::uint64_t seed = 0;
  float body_scale = 1.0f;
  /// The database skeleton scaled by body_scale.
  Skeleton performer_skeleton;
  RoomPlacement room{};
  /// T_tracker_model, the known model -> tracker transform.
  Transform tracker_from_model{};
  /// Per sensor of the set, the mounting offset T_joint_sensor (metres at performer size).
  std::vector<Transform> joint_from_sensor;
  /// Steps of the arms-down hold and of the raise into the T-pose (both 0 without an arms-down
  /// hold); they come first, before hold_steps.
  int arms_down_steps = 0;
  int arms_down_transition_steps = 0;
  /// Steps of the T-pose hold and of the blend into the motion, after the arms-down steps.
  int hold_steps = 0;
  int transition_steps = 0;
  /// The T-pose hold's first step: after the arms-down hold and the raise.
  int tpose_hold_start_step() const { return arms_down_steps + arms_down_transition_steps; }
  /// The motion's first step: after the arms-down hold, the raise, the T-pose hold and the blend.
  int motion_start_step() const { return tpose_hold_start_step() + hold_steps + transition_steps; }
  /// Per step: the performer's pose (performer skeleton, model frame) and, per sensor, its
  /// joint's pose T_model_joint (performer size).
  std::vector<Pose> poses;
  std::vector<std::array<Transform, kMaxSensors>> sensor_joints;
};

struct Simulation {
  /// One step per pose, at t = step / rate_hz; sensors named and ordered as in the set.
  Recording recording;
  SimulationTruth truth;
};

/// Simulates the trackers of sensor_set on a performer playing motion (local poses of
/// skeleton, model frame, at rate_hz). tpose: the pose held first; nullptr: the skeleton's rest
/// pose with the first motion frame's root translation. Throws std::invalid_argument for no
/// motion, a non-positive rate, a pose whose joint count differs from the skeleton's, a set
/// that is empty or names a missing joint, or options out of range (scale not positive, noise
/// or durations negative, min above max, arms_down_angle_rad outside (0, pi)); with an arms-down
/// hold also for a hand sensor's joint without a shoulder (grandparent) or a hand straight above
/// or below its shoulder in the held pose.
Simulation simulate(const Skeleton& skeleton, const Pose* tpose, std::span<const Pose> motion, double rate_hz,
                    const SensorSet& sensor_set, const SimulationOptions& options);

/// A clip ready for simulate().
struct SimulationSource {
  Skeleton skeleton;
  /// File frame 0 when it is a T-pose.
  std::optional<Pose> tpose;
  /// The frames after the T-pose and its blend-in (from file frame skip_frames when frame 0 is
  /// a T-pose, else every frame).
  std::vector<Pose> motion;
  double rate_hz = 0.0;
};

/// Reads a BVH clip (or an AMC clip with its ASF skeleton, found by CMU's naming, in the ASF's
/// units instead of metres_per_unit: tools/asf_amc.h) for simulation at its true rate fps (0:
/// the header's; 120 Hz for AMC). Throws
/// std::invalid_argument naming the file when it cannot be read or converted or has no motion
/// left.
SimulationSource load_simulation_source(const std::filesystem::path& file, float metres_per_unit, double fps,
                                        bool frame0_is_tpose, int skip_frames = 10);

}  // namespace sparsecap::sim
