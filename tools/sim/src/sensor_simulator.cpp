#include "sparsecap/sim/sensor_simulator.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <string_view>

#include "sparsecap/core/forward_kinematics.h"
#include "sparsecap/core/sensor_features.h"
#include "sparsecap/core/tracker_sample.h"
#include "sparsecap/sim/random.h"
#include "sparsecap/tools/asf_amc.h"
#include "sparsecap/tools/bvh.h"
#include "sparsecap/tools/bvh_pose.h"

namespace sparsecap::sim {
namespace {

// Independent random streams (derive_seed), so that one feature does not shift another's numbers.
// The arms-down steps draw their noise from their own stream: every later reading is then the
// same with and without the arms-down hold.
enum Stream : std::uint64_t {
  kRoomStream = 1,
  kOffsetStream = 2,
  kNoiseStream = 3,
  kDropoutStream = 4,
  kArmsDownNoiseStream = 5,
  kArmsDownWobbleStream = 6,
  kPerformerStream = 7
};

constexpr double kPi = 3.14159265358979323846;

void check(bool ok, const char* what) {
  if (!ok) throw std::invalid_argument(std::string("simulate: ") + what);
}

Pose scaled(const Pose& pose, float factor) {
  Pose p = pose;
  for (int j = 0; j < p.joint_count; ++j) p.local_translations[static_cast<std::size_t>(j)] *= factor;
  return p;
}

Pose blend(const Pose& a, const Pose& b, float alpha) {
  Pose p = a;
  for (int j = 0; j < p.joint_count; ++j) {
    const auto k = static_cast<std::size_t>(j);
    p.local_rotations[k] = a.local_rotations[k].slerp(alpha, b.local_rotations[k]).normalized();
    p.local_translations[k] = (1.0f - alpha) * a.local_translations[k] + alpha * b.local_translations[k];
  }
  return p;
}

/// Steps of a hold of seconds at rate_hz: at least one for any hold, none for 0 s.
int hold_step_count(double seconds, double rate_hz) {
  return seconds > 0.0 ? std::max(1, static_cast<int>(std::ceil(seconds * rate_hz - 1e-9))) : 0;
}

/// held with the arm of each hand sensor of set ("lhand", "rhand"; an absent one is skipped)
/// lowered by angle_rad: the shoulder (the hand joint's grandparent) turned about the model-frame
/// axis +Y x (hand - shoulder), which moves the hand down, so upper arm, forearm and hand swing
/// rigidly. With wobble_rad > 0 each lowered arm's collar (the shoulder's parent) and elbow (the
/// hand joint's parent) also turn by a uniform angle in [0, wobble_rad] about a uniform axis
/// (drawn from rng): what a real performer adds to a rigid swing. Throws std::invalid_argument
/// when held is not a valid pose of skeleton, or a hand joint has no grandparent or lies
/// straight above or below it.
Pose arms_lowered(const Skeleton& skeleton, const SensorSet& set, const Pose& held, float angle_rad, float wobble_rad,
                  Random& rng) {
  const auto at = [](JointIndex j) { return static_cast<std::size_t>(j); };
  std::vector<Transform> world(at(skeleton.joint_count()));
  check(ForwardKinematicsJob{&skeleton, &held, world}.run() == Result::ok, "the held pose is not valid");
  Pose lowered = held;
  for (const char* hand_sensor : {"lhand", "rhand"}) {
    const int sensor = set.find(hand_sensor);
    if (sensor < 0) continue;
    const JointIndex hand = set.sensors[static_cast<std::size_t>(sensor)].joint;
    const JointIndex forearm = skeleton.parent(hand);
    const JointIndex shoulder = forearm == kNoJoint ? kNoJoint : skeleton.parent(forearm);
    check(shoulder != kNoJoint, "a hand sensor's joint has no shoulder (grandparent) to lower the arm about");
    const Vec3 shoulder_to_hand = world[at(hand)].translation - world[at(shoulder)].translation;
    const Vec3 axis = Vec3::UnitY().cross(shoulder_to_hand);
    check(axis.norm() > 1e-3f * shoulder_to_hand.norm(),
          "a hand lies straight above or below its shoulder in the held pose");
    const Quat world_turn(Eigen::AngleAxisf(angle_rad, axis.normalized()));
    const JointIndex above_shoulder = skeleton.parent(shoulder);
    const Quat parent_world = above_shoulder == kNoJoint ? Quat::Identity() : world[at(above_shoulder)].rotation;
    Quat& local = lowered.local_rotations[at(shoulder)];
    local = (parent_world.conjugate() * world_turn * parent_world * local).normalized();
    if (wobble_rad > 0.0f) {
      for (const JointIndex j : {above_shoulder, forearm}) {
        if (j == kNoJoint) continue;
        const Vec3 wobble_axis = rng.unit_vector();
        const auto wobble = static_cast<float>(rng.uniform(0.0, wobble_rad));
        Quat& q = lowered.local_rotations[at(j)];
        q = (q * Quat(Eigen::AngleAxisf(wobble, wobble_axis))).normalized();
      }
    }
  }
  return lowered;
}

/// The performer's own T-pose (SimulationOptions::own_tpose_rad): each arm with a hand sensor
/// lowered at the shoulder, bent forward at the elbow and turned about the forearm, in the world
/// frame of held, by random fractions of angle_rad drawn from rng.
Pose own_tpose(const Skeleton& skeleton, const SensorSet& set, const Pose& held, float angle_rad, Random& rng) {
  const auto at = [](JointIndex j) { return static_cast<std::size_t>(j); };
  Pose out = held;
  for (const char* hand_sensor : {"lhand", "rhand"}) {
    const int sensor = set.find(hand_sensor);
    if (sensor < 0) continue;
    const JointIndex hand = set.sensors[static_cast<std::size_t>(sensor)].joint;
    const JointIndex elbow = skeleton.parent(hand);
    const JointIndex shoulder = elbow == kNoJoint ? kNoJoint : skeleton.parent(elbow);
    check(shoulder != kNoJoint, "a hand sensor's joint has no shoulder (grandparent) for the own T-pose");
    const double lower = angle_rad * rng.uniform(0.5, 1.0);
    const double bend = angle_rad * rng.uniform(0.5, 1.0);
    const double turn = angle_rad * rng.uniform(0.5, 1.0) * (rng.uniform() < 0.5 ? -1.0 : 1.0);
    // Turns the subtree of joint j about the world axis (through the joint) by angle.
    const auto turn_world = [&](JointIndex j, const Vec3& axis, double angle) {
      std::vector<Transform> world(at(skeleton.joint_count()));
      check(ForwardKinematicsJob{&skeleton, &out, world}.run() == Result::ok, "the held pose is not valid");
      const JointIndex parent = skeleton.parent(j);
      const Quat parent_world = parent == kNoJoint ? Quat::Identity() : world[at(parent)].rotation;
      Quat& local = out.local_rotations[at(j)];
      local =
          (parent_world.conjugate() * Quat(Eigen::AngleAxisf(static_cast<float>(angle), axis)) * parent_world * local)
              .normalized();
    };
    std::vector<Transform> world(at(skeleton.joint_count()));
    check(ForwardKinematicsJob{&skeleton, &out, world}.run() == Result::ok, "the held pose is not valid");
    Vec3 lateral = world[at(hand)].translation - world[at(shoulder)].translation;
    lateral.y() = 0.0f;
    check(lateral.norm() > 1e-3f, "a hand lies straight above or below its shoulder in the held pose");
    // Each turn moves the arm toward a direction d: about lateral x d. Forward is left x up,
    // with left from the left hand toward the right's opposite (the T-pose's own facing).
    const Vec3 out_dir = lateral.normalized();
    const Vec3 left_dir = std::string_view(hand_sensor) == "lhand" ? out_dir : Vec3(-out_dir);
    const Vec3 forward = left_dir.cross(Vec3::UnitY()).normalized();
    (void)turn_world(shoulder, out_dir.cross(-Vec3::UnitY()).normalized(), lower);
    (void)turn_world(elbow, out_dir.cross(forward).normalized(), bend);
    const std::vector<Transform> bent = [&] {
      std::vector<Transform> w(at(skeleton.joint_count()));
      check(ForwardKinematicsJob{&skeleton, &out, w}.run() == Result::ok, "the held pose is not valid");
      return w;
    }();
    const Vec3 forearm = (bent[at(hand)].translation - bent[at(elbow)].translation).normalized();
    (void)turn_world(hand, forearm, turn);
  }
  return out;
}

Vec3 gaussian_vector(Random& rng, double sigma) {
  const double x = rng.normal(), y = rng.normal(), z = rng.normal();
  return Vec3(static_cast<float>(sigma * x), static_cast<float>(sigma * y), static_cast<float>(sigma * z));
}

}  // namespace

Transform tracker_from_model(const RoomPlacement& room) {
  const Transform placement{Quat(Eigen::AngleAxisf(room.yaw_rad, Vec3::UnitY())), room.offset_m};
  return Transform{is900_from_model_axes(), Vec3::Zero()} * placement;
}

CalibrationFrame mark_frame(const RoomPlacement& room, float known_scale) {
  CalibrationFrame frame;
  frame.facing_yaw_rad = -room.yaw_rad;
  frame.translation = -(Quat(Eigen::AngleAxisf(-room.yaw_rad, Vec3::UnitY())) * room.offset_m);
  frame.scale = known_scale;
  return frame;
}

Simulation simulate(const Skeleton& skeleton, const Pose* tpose, std::span<const Pose> motion, double rate_hz,
                    const SensorSet& sensor_set, const SimulationOptions& o) {
  check(!motion.empty(), "no motion frames");
  check(std::isfinite(rate_hz) && rate_hz > 0.0, "the rate must be positive");
  check(sensor_set.count >= 1 && sensor_set.count <= kMaxSensors, "the sensor set is empty");
  for (int i = 0; i < sensor_set.count; ++i) {
    const JointIndex j = sensor_set.sensors[static_cast<std::size_t>(i)].joint;
    check(j >= 0 && j < skeleton.joint_count(), "a sensor names a joint the skeleton does not have");
  }
  for (const Pose& p : motion)
    check(p.joint_count == skeleton.joint_count(), "a motion pose has the wrong joint count");
  check(tpose == nullptr || tpose->joint_count == skeleton.joint_count(), "the T-pose has the wrong joint count");
  check(std::isfinite(o.body_scale) && o.body_scale > 0.0f, "body_scale must be positive");
  check(o.offset_min_m >= 0.0f && o.offset_min_m <= o.offset_max_m, "offset_min_m must lie in [0, offset_max_m]");
  check(o.offset_min_rad >= 0.0f && o.offset_min_rad <= o.offset_max_rad,
        "offset_min_rad must lie in [0, offset_max_rad]");
  check(o.position_noise_m >= 0.0f && o.rotation_noise_rad >= 0.0f, "noise must not be negative");
  check(o.room_half_extent_m >= 0.0f, "room_half_extent_m must not be negative");
  check(o.tpose_hold_s >= 0.0 && o.transition_s >= 0.0 && o.arms_down_hold_s >= 0.0 && o.arms_down_transition_s >= 0.0,
        "durations must not be negative");
  check(std::isfinite(o.arms_down_angle_rad) && o.arms_down_angle_rad > 0.0f &&
            o.arms_down_angle_rad < static_cast<float>(kPi),
        "arms_down_angle_rad must lie in (0, pi)");
  check(std::isfinite(o.arms_down_wobble_rad) && o.arms_down_wobble_rad >= 0.0f,
        "arms_down_wobble_rad must not be negative");
  check(o.dropouts_per_minute >= 0.0 && o.dropout_min_s > 0.0 && o.dropout_min_s <= o.dropout_max_s,
        "dropout rate must not be negative and 0 < dropout_min_s <= dropout_max_s");

  Simulation sim;
  SimulationTruth& truth = sim.truth;
  const int n = sensor_set.count;
  truth.seed = o.seed;
  truth.body_scale = o.body_scale;
  truth.performer_skeleton = skeleton;
  truth.performer_skeleton.scale(o.body_scale);

  // Room placement.
  if (o.random_room) {
    Random rng(derive_seed(o.seed, kRoomStream));
    truth.room.yaw_rad = static_cast<float>(rng.uniform(-kPi, kPi));
    const double e = o.room_half_extent_m;
    const double x = rng.uniform(-e, e), z = rng.uniform(-e, e);
    truth.room.offset_m = Vec3(static_cast<float>(x), 0.0f, static_cast<float>(z));
  } else {
    truth.room = o.room;
  }
  truth.tracker_from_model = tracker_from_model(truth.room);

  // Mounting offsets, fixed for the clip.
  {
    Random rng(derive_seed(o.seed, kOffsetStream));
    truth.joint_from_sensor.assign(static_cast<std::size_t>(n), Transform::identity());
    for (Transform& offset : truth.joint_from_sensor) {
      if (!o.mounting_offsets) continue;
      const Vec3 direction = rng.unit_vector();
      const double length = rng.uniform(o.offset_min_m, o.offset_max_m);
      const Vec3 axis = rng.unit_vector();
      const double angle = rng.uniform(o.offset_min_rad, o.offset_max_rad);
      offset.translation = direction * static_cast<float>(length);
      offset.rotation = Quat(Eigen::AngleAxisf(static_cast<float>(angle), axis));
    }
  }

  // The performer's poses: arms-down hold, raise, T-pose hold, blend, motion; all scaled.
  Random performer(derive_seed(o.seed, kPerformerStream));
  const Pose hold_pose = [&] {
    Pose held = tpose != nullptr ? *tpose : Pose::rest(skeleton);
    if (tpose == nullptr) held.local_translations[0] = motion.front().local_translations[0];
    if (o.own_tpose_rad > 0.0f) held = own_tpose(skeleton, sensor_set, held, o.own_tpose_rad, performer);
    return held;
  }();
  // On the mark: the whole clip moved so that the held pose's root stands above the model
  // origin with its lowest joint or End Site on the floor (y = 0).
  Vec3 mark_shift = Vec3::Zero();
  if (o.tpose_on_mark) {
    std::vector<Transform> world(static_cast<std::size_t>(skeleton.joint_count()));
    check(ForwardKinematicsJob{&skeleton, &hold_pose, world}.run() == Result::ok, "the held pose is not valid");
    float lowest = world[0].translation.y();
    for (JointIndex j = 0; j < skeleton.joint_count(); ++j) {
      const Transform& t = world[static_cast<std::size_t>(j)];
      lowest = std::min(lowest, t.translation.y());
      if (skeleton.has_end_site(j)) lowest = std::min(lowest, end_site_position(skeleton, j, t).y());
    }
    mark_shift = Vec3(-world[0].translation.x(), -lowest, -world[0].translation.z());
  }
  const auto placed = [&](Pose p) {
    p.local_translations[0] += mark_shift;
    return scaled(p, o.body_scale);
  };
  const bool hold = o.tpose_hold_s > 0.0;
  const bool arms_down_hold = hold && o.arms_down_hold_s > 0.0;
  truth.arms_down_steps = arms_down_hold ? hold_step_count(o.arms_down_hold_s, rate_hz) : 0;
  truth.arms_down_transition_steps =
      arms_down_hold ? static_cast<int>(std::lround(o.arms_down_transition_s * rate_hz)) : 0;
  truth.hold_steps = hold_step_count(o.tpose_hold_s, rate_hz);
  truth.transition_steps = hold ? static_cast<int>(std::lround(o.transition_s * rate_hz)) : 0;
  const std::size_t steps = static_cast<std::size_t>(truth.motion_start_step()) + motion.size();
  truth.poses.reserve(steps);
  // Appends count poses strictly between from and to, smoothstep-spaced.
  const auto append_blend = [&](const Pose& from, const Pose& to, int count) {
    for (int k = 0; k < count; ++k) {
      const float a = static_cast<float>(k + 1) / static_cast<float>(count + 1);
      truth.poses.push_back(placed(blend(from, to, a * a * (3.0f - 2.0f * a))));
    }
  };
  if (arms_down_hold) {
    Random wobble_rng(derive_seed(o.seed, kArmsDownWobbleStream));
    const Pose lowered =
        arms_lowered(skeleton, sensor_set, hold_pose, o.arms_down_angle_rad, o.arms_down_wobble_rad, wobble_rng);
    truth.poses.insert(truth.poses.end(), static_cast<std::size_t>(truth.arms_down_steps), placed(lowered));
    append_blend(lowered, hold_pose, truth.arms_down_transition_steps);
  }
  truth.poses.insert(truth.poses.end(), static_cast<std::size_t>(truth.hold_steps), placed(hold_pose));
  append_blend(hold_pose, motion.front(), truth.transition_steps);
  for (const Pose& p : motion) truth.poses.push_back(placed(p));

  // Dropout schedule: per step, the hidden sensor or -1; none before the motion.
  std::vector<int> hidden(steps, -1);
  if (o.dropouts_per_minute > 0.0) {
    Random rng(derive_seed(o.seed, kDropoutStream));
    const double mean_gap = 60.0 / o.dropouts_per_minute;
    const double start = static_cast<double>(truth.motion_start_step()) / rate_hz;
    const double end = static_cast<double>(steps) / rate_hz;
    double t = start + rng.exponential(mean_gap);
    while (t < end) {
      const int sensor = std::min(n - 1, static_cast<int>(rng.uniform() * n));
      const double duration = rng.uniform(o.dropout_min_s, o.dropout_max_s);
      const auto first = static_cast<std::size_t>(std::ceil(t * rate_hz - 1e-9));
      for (std::size_t k = first; k < steps && static_cast<double>(k) / rate_hz < t + duration; ++k) hidden[k] = sensor;
      t += duration + rng.exponential(mean_gap);
    }
  }

  // Readings.
  Random noise(derive_seed(o.seed, kNoiseStream));
  Random arms_down_noise(derive_seed(o.seed, kArmsDownNoiseStream));
  const auto arms_down_end = static_cast<std::size_t>(truth.tpose_hold_start_step());
  const double position_sigma = o.noise_per_axis ? o.position_noise_m : o.position_noise_m / std::sqrt(3.0);
  // Sway and tremor of the holds: per sensor, a weight, phases and a tremor axis.
  const auto hold_end = static_cast<std::size_t>(truth.tpose_hold_start_step() + truth.hold_steps);
  std::array<float, kMaxSensors> sway_weight{};
  std::array<std::array<double, 3>, kMaxSensors> phase{};
  std::array<Vec3, kMaxSensors> tremor_axis{};
  {
    const int hands[2] = {sensor_set.find("lhand"), sensor_set.find("rhand")};
    const int ankles[2] = {sensor_set.find("lankle"), sensor_set.find("rankle")};
    // One body sway (shared phases); per hand a tremor phase and axis.
    const double phase_x = performer.uniform(0.0, 2.0 * kPi), phase_z = performer.uniform(0.0, 2.0 * kPi);
    for (int i = 0; i < n; ++i) {
      const auto s = static_cast<std::size_t>(i);
      const bool hand = i == hands[0] || i == hands[1];
      const bool ankle = i == ankles[0] || i == ankles[1];
      sway_weight[s] = hand ? 2.0f : ankle ? 0.2f : 1.0f;
      phase[s] = {phase_x, phase_z, performer.uniform(0.0, 2.0 * kPi)};
      tremor_axis[s] = hand ? performer.unit_vector() : Vec3::Zero();
    }
  }
  check(std::isfinite(o.sway_m) && o.sway_m >= 0.0f && std::isfinite(o.tremor_m) && o.tremor_m >= 0.0f &&
            std::isfinite(o.own_tpose_rad) && o.own_tpose_rad >= 0.0f,
        "sway, tremor and the own T-pose must not be negative");
  const auto hold_drift = [&](std::size_t k, int i) -> Vec3 {
    if (o.sway_m <= 0.0f && o.tremor_m <= 0.0f) return Vec3::Zero();
    double fade = 1.0;
    if (k >= hold_end) {
      if (truth.transition_steps <= 0 || k >= hold_end + static_cast<std::size_t>(truth.transition_steps))
        return Vec3::Zero();
      fade = 1.0 - static_cast<double>(k - hold_end + 1) / static_cast<double>(truth.transition_steps + 1);
    }
    const auto s = static_cast<std::size_t>(i);
    const double t = static_cast<double>(k) / rate_hz;
    const double sway = o.sway_m * sway_weight[s];
    const Vec3 model(static_cast<float>(sway * std::sin(2.0 * kPi * o.sway_hz[0] * t + phase[s][0])), 0.0f,
                     static_cast<float>(sway * std::sin(2.0 * kPi * o.sway_hz[1] * t + phase[s][1])));
    const Vec3 tremor =
        tremor_axis[s] * static_cast<float>(o.tremor_m * std::sin(2.0 * kPi * o.tremor_hz * t + phase[s][2]));
    return static_cast<float>(fade) * (model + tremor);
  };
  const double rotation_sigma = o.rotation_noise_rad / std::sqrt(3.0);
  Recording& rec = sim.recording;
  for (int i = 0; i < n; ++i) rec.sensors.emplace_back(sensor_set.sensors[static_cast<std::size_t>(i)].name_view());
  rec.steps.reserve(steps);
  truth.sensor_joints.resize(steps);
  std::vector<Transform> world(static_cast<std::size_t>(skeleton.joint_count()));
  std::array<RecordingSample, kMaxSensors> last{};
  for (std::size_t k = 0; k < steps; ++k) {
    const ForwardKinematicsJob fk{&truth.performer_skeleton, &truth.poses[k], world};
    if (fk.run() != Result::ok) throw std::invalid_argument("simulate: forward kinematics failed");
    RecordingStep step;
    step.time_s = static_cast<double>(k) / rate_hz;
    Random& step_noise = k < arms_down_end ? arms_down_noise : noise;
    for (int i = 0; i < n; ++i) {
      const auto s = static_cast<std::size_t>(i);
      const Transform& joint = world[static_cast<std::size_t>(sensor_set.sensors[s].joint)];
      truth.sensor_joints[k][s] = joint;
      const Transform reading = truth.tracker_from_model * joint * truth.joint_from_sensor[s];
      // Noise is drawn for every sample, hidden or not, so dropouts leave the others' noise unchanged.
      const Vec3 dp = gaussian_vector(step_noise, position_sigma);
      const Vec3 dq = gaussian_vector(step_noise, rotation_sigma);
      RecordingSample sample;
      sample.sensor = i;
      sample.position = reading.translation + dp + truth.tracker_from_model.rotation * hold_drift(k, i);
      Quat q = (rotation_exp(dq) * reading.rotation).normalized();
      if (q.w() < 0.0f) q = Quat(-q.w(), -q.x(), -q.y(), -q.z());
      sample.orientation = q;
      sample.tracked = true;
      if (hidden[k] == i) {
        sample = last[s];
        sample.tracked = false;
      } else {
        last[s] = sample;
      }
      step.samples.push_back(sample);
    }
    rec.steps.push_back(std::move(step));
  }
  return sim;
}

SimulationSource load_simulation_source(const std::filesystem::path& file, float metres_per_unit, double fps,
                                        bool frame0_is_tpose, int skip_frames) {
  const auto fail = [&](const std::string& why) {
    throw std::invalid_argument("load_simulation_source: " + file.string() + ": " + why);
  };
  tools::BvhReadResult r;
  if (tools::is_amc_path(file)) {
    // An AMC clip with its ASF skeleton (CMU's naming), in the ASF's own units.
    const std::optional<std::filesystem::path> asf = tools::find_asf_for_amc(file);
    if (!asf) fail("no ASF skeleton for this AMC file (looked for SUBJECT.asf, then the folder's only .asf)");
    tools::AsfAmcReadOptions read;
    read.fps = fps;
    tools::AsfAmcReadResult amc = tools::read_asf_amc_files(*asf, file, read);
    if (!amc.ok()) fail(amc.error->format(amc.error_in_amc ? file.string() : asf->string()));
    r.clip = std::move(amc.clip);
    metres_per_unit = amc.metres_per_unit;
  } else {
    tools::BvhReadOptions read;
    read.fps_override = fps;
    r = tools::read_bvh_file(file, read);
    if (!r.ok()) fail(r.error->format(file.string()));
  }
  SimulationSource source;
  if (tools::bvh_to_skeleton(r.clip, metres_per_unit, source.skeleton) != Result::ok) fail("bad skeleton");
  source.rate_hz = 1.0 / r.clip.frame_time_s;
  const int first = frame0_is_tpose ? std::max(1, skip_frames) : 0;
  if (frame0_is_tpose) {
    Pose p;
    if (tools::bvh_frame_to_pose(r.clip, 0, metres_per_unit, p) != Result::ok) fail("bad frame 0");
    source.tpose = p;
  }
  if (first >= r.clip.frame_count) fail("no motion after the T-pose and its blend-in");
  source.motion.resize(static_cast<std::size_t>(r.clip.frame_count - first));
  for (int f = first; f < r.clip.frame_count; ++f) {
    if (tools::bvh_frame_to_pose(r.clip, f, metres_per_unit, source.motion[static_cast<std::size_t>(f - first)]) !=
        Result::ok) {
      fail("bad frame " + std::to_string(f));
    }
  }
  return source;
}

}  // namespace sparsecap::sim
