#include "sparsecap/core/reconstructor.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <limits>
#include <numbers>

#include <Eigen/SVD>

#include "sparsecap/core/forward_kinematics.h"
#include "sparsecap/core/global_pose_model.h"

namespace sparsecap {
namespace {

using Clock = std::chrono::steady_clock;

float micros_since(Clock::time_point start) {
  return std::chrono::duration<float, std::micro>(Clock::now() - start).count();
}

constexpr const char* kMethodNames[] = {"ik", "nn", "blend", "linear", "kcca", "kcca-global", "krr"};

// Recent samples of one sensor, oldest overwritten first.
struct SensorHistory {
  static constexpr int kCapacity = 64;
  std::array<double, kCapacity> time{};
  std::array<SensorSample, kCapacity> sample{};
  int count = 0;
  int newest = -1;
  double last_tracked_time = -std::numeric_limits<double>::infinity();
  bool ever_tracked = false;
  // The two most recent tracked samples, for prediction across a gap.
  SensorSample tracked_now{}, tracked_before{};
  double tracked_now_time = 0.0, tracked_before_time = 0.0;
  int tracked_count = 0;

  void push(double t, const SensorSample& s) {
    newest = (newest + 1) % kCapacity;
    time[static_cast<std::size_t>(newest)] = t;
    sample[static_cast<std::size_t>(newest)] = s;
    count = std::min(count + 1, kCapacity);
  }
  void push_tracked(double t, const SensorSample& s) {
    tracked_before = tracked_now;
    tracked_before_time = tracked_now_time;
    tracked_now = s;
    tracked_now_time = t;
    tracked_count = std::min(tracked_count + 1, 2);
    last_tracked_time = t;
    ever_tracked = true;
    push(t, s);
  }
  // Constant linear and angular velocity from the last two tracked samples.
  SensorSample predict(double t) const {
    if (tracked_count < 2 || tracked_now_time <= tracked_before_time) return tracked_now;
    const auto span = static_cast<float>(tracked_now_time - tracked_before_time);
    const auto ahead = static_cast<float>(t - tracked_now_time);
    const float r = ahead / span;
    SensorSample out;
    out.position = tracked_now.position + (tracked_now.position - tracked_before.position) * r;
    const Vec3 w = rotation_log(tracked_now.orientation * tracked_before.orientation.conjugate());
    out.orientation = (rotation_exp(w * r) * tracked_now.orientation).normalized();
    return out;
  }
  // The sample at time t, interpolated between the two entries around it; clamped to the oldest
  // and newest entries.
  SensorSample at(double t) const {
    const SensorSample& latest = sample[static_cast<std::size_t>(newest)];
    if (t >= time[static_cast<std::size_t>(newest)]) return latest;
    int later = newest;
    for (int n = 1; n < count; ++n) {
      const int earlier = (newest - n + kCapacity) % kCapacity;
      const double te = time[static_cast<std::size_t>(earlier)];
      if (te <= t) {
        const double tl = time[static_cast<std::size_t>(later)];
        const auto alpha = static_cast<float>(tl > te ? (t - te) / (tl - te) : 0.0);
        const SensorSample& a = sample[static_cast<std::size_t>(earlier)];
        const SensorSample& b = sample[static_cast<std::size_t>(later)];
        return {a.position + alpha * (b.position - a.position), a.orientation.slerp(alpha, b.orientation).normalized()};
      }
      later = earlier;
    }
    return sample[static_cast<std::size_t>(later)];
  }
};

// The swivel model's input: 1, then the end joint's rotation matrix (column-major) and position
// in the reference joint's frame (the root sensor's joint: the pelvis), database size.
constexpr int kSwivelFeatures = 13;
Eigen::Matrix<float, kSwivelFeatures, 1> swivel_features(const Transform& reference, const Transform& end) {
  const Eigen::Matrix3f r = (reference.rotation.conjugate() * end.rotation).normalized().toRotationMatrix();
  const Vec3 p = reference.rotation.conjugate() * (end.translation - reference.translation);
  Eigen::Matrix<float, kSwivelFeatures, 1> phi;
  phi[0] = 1.0f;
  for (int i = 0; i < 9; ++i) phi[1 + i] = r(i % 3, i / 3);
  phi.tail<3>() = p;
  return phi;
}

// Stage 1's output: the newest sample of every sensor (tracked, or bridged by prediction) and
// which sensors are live, predicted and lost this frame (bit i: sensor i).
struct SensorsNow {
  std::array<SensorSample, kMaxSensors> now{};
  std::uint32_t live = 0, predicted = 0, lost = 0;
};

// How stage 3 searches and stage 4 predicts this frame.
struct SearchPlan {
  bool global_model = false;  // the blob's global model predicts (kGlobalKernelRidge, every sensor live)
  bool search = false;        // look the neighbours up (false: kIkOnly, or krr without the confidence search)
  int k = 1;                  // neighbours wanted
};

// Stage 4's report.
struct ModelOutcome {
  int training_count = 0;  // samples of the local model (0: global model or kIkOnly)
  bool fell_back = false;  // the local regression fell back (LocalRegressionInfo::fallback)
};

}  // namespace

const char* method_name(ReconstructionMethod method) {
  const auto i = static_cast<std::size_t>(method);
  return i < std::size(kMethodNames) ? kMethodNames[i] : "unknown";
}

bool parse_method(const char* name, ReconstructionMethod* out_method) {
  if (name == nullptr || out_method == nullptr) return false;
  for (std::size_t i = 0; i < std::size(kMethodNames); ++i) {
    if (std::strcmp(name, kMethodNames[i]) == 0) {
      *out_method = static_cast<ReconstructionMethod>(i);
      return true;
    }
  }
  return false;
}

bool ReconstructorConfig::validate() const {
  return static_cast<int>(method) <= static_cast<int>(ReconstructionMethod::kGlobalKernelRidge) && k >= 1 &&
         k <= kMaxNeighbours && regression.validate() && knn_epsilon >= 0.0f && is_valid(filter) &&
         (enabled_sensors & 1u) != 0 && bridge_s >= 0.0f && feature_dt_s >= 0.0f && input_filter_options.validate() &&
         leg_swivel_weight <= 1.0f && arm_swivel_weight <= 1.0f && !std::isnan(leg_swivel_weight) &&
         !std::isnan(arm_swivel_weight) && std::isfinite(far_start) && std::isfinite(far_end) &&
         std::isfinite(torso_align_prior) && std::isfinite(torso_reach_prior) && torso_max_turn_deg >= 0.0f &&
         std::isfinite(torso_max_turn_deg);
}

MethodSwivelWeight method_swivel_weight(ReconstructionMethod method) {
  switch (method) {
    case ReconstructionMethod::kIkOnly: return {1.0f, 1.0f};
    case ReconstructionMethod::kGlobalKernelRidge: return {0.5f, 0.5f};
    default: return {1.0f, 1.0f};
  }
}

ReconstructorConfig product_config(const BlobView& blob) {
  ReconstructorConfig config;
  config.method = blob.valid() && blob.has_global_model() ? ReconstructionMethod::kGlobalKernelRidge
                                                          : ReconstructionMethod::kKernelCca;
  config.input_filter = true;
  return config;
}

struct Reconstructor::State {
  const BlobView* blob = nullptr;
  ReconstructorConfig config{};
  Skeleton skeleton;
  SensorSet sensor_set;
  Pose base_pose;  // calibration T-pose (or rest): the IK-only start and the constant joints
  float dt_s = 1.0f / 60.0f;
  int feature_dimension = 0;
  std::array<std::uint8_t, kMaxFeatureDimension> sensor_of_dimension{};
  std::uint32_t all_sensors = 0;
  // Output layout of the local model: animated joints except the root, 4 numbers each.
  std::array<JointIndex, kMaxJoints> output_joints{};
  int output_joint_count = 0;
  std::array<LimbChain, kMaxSensors> limbs{};
  std::array<bool, kMaxSensors> has_limb{};
  // Per limb: LimbSwivel of its kind, and the learnt mid-joint side in the end joint's frame:
  // the database's mean side, and (with a root sensor) a linear model of the side from the end
  // joint's pose in the root sensor's joint frame (swivel_features).
  std::array<LimbSwivel, kMaxSensors> limb_swivel{};
  std::array<Vec3, kMaxSensors> swivel_in_end{};
  std::array<Eigen::Matrix<float, kSwivelFeatures, 3>, kMaxSensors> swivel_model{};
  std::array<bool, kMaxSensors> has_swivel_model{};
  std::array<float, kMaxSensors> swivel_weight{};
  // Limbs whose end joint lies above the pelvis in the base pose (arms), and the joint the torso
  // lean turns about: the root's child that every arm hangs from (kNoJoint: no lean).
  std::array<bool, kMaxSensors> arm{};
  JointIndex torso_pivot = kNoJoint;
  // Sensors in IK order: limbs whose root is nearer the skeleton's root first, so a spine chain
  // (a head tracker's chest-neck-head) is solved before the arms hanging off it.
  std::array<int, kMaxSensors> ik_order{};
  // Sensors on the spine (a head tracker): their chain's root is an ancestor of another limb's
  // root. Two-bone IK would bend the chest to reach them and throw the arms off; instead the
  // joint only takes the sensor's world rotation after the limbs' IK (its position is a feature).
  std::array<bool, kMaxSensors> spine_sensor{};
  // Sensor 0 sits on the skeleton's root (the pelvis): the root takes its reading. Otherwise
  // (the right hand alone) sensor 0 is a limb like the others and the body is placed from it.
  bool reference_on_root = true;
  // The first sensor that is a limb: 1 with a root sensor, else 0.
  int first_limb_sensor() const { return reference_on_root ? 1 : 0; }
  std::array<SensorHistory, kMaxSensors> history{};
  std::array<SensorFilter, kMaxSensors> input_filters{};
  // Neighbours of this frame and of the previous one.
  std::array<Neighbour, kMaxNeighbours> neighbours{}, previous{};
  int neighbour_count = 0, previous_count = 0;
  // Training set of the local model.
  std::array<std::uint32_t, kMaxTrainingSamples> training_poses{};
  std::array<float, kMaxTrainingSamples> training_distances{};
  std::array<float, kMaxTrainingSamples * kMaxRegressionInput> inputs{};
  std::array<float, kMaxTrainingSamples * kMaxRegressionOutput> outputs{};
  std::array<float, kMaxRegressionInput> query{};
  std::array<float, kMaxRegressionOutput> prediction{};
  std::array<std::uint32_t, kMaxTrainingSamples> global_poses{};
  int global_count = 0;
  std::unique_ptr<LocalRegressionScratch> scratch;
  std::unique_ptr<GlobalPoseModelScratch> global_scratch;
  TemporalFilter filter;
  std::array<Transform, kMaxJoints> world{};

  // Sets limb_swivel and arm from the config (legs: end joint below the pelvis sensor's joint in
  // the base pose) and learns swivel_in_end for the limbs that take it from their end sensor.
  Result learn_limb_swivels(const BlobView& database, const ReconstructorConfig& settings);
  Pose work;
  std::array<float, kMaxFeatureDimension> raw{};
  // Sized to the longest feature row and zero past the feature dimension, so the global model
  // reads it as the blob's zero-padded row.
  alignas(64) std::array<float, blob::kMaxFeatureStride> standardised{};
  static_assert(blob::round_up(kMaxFeatureDimension, blob::kFeatureStrideMultiple) <= blob::kMaxFeatureStride);
  std::array<std::uint16_t, kMaxFeatureDimension> masked_dims{};

  // The stages of step(), in order; each reads only its parameters and the start-up state above
  // and writes only what it names. None allocates.
  // 1. Pushes each enabled sensor's sample (input-filtered when configured) or, within the
  //    bridge, its prediction into its history; fills out_sensors.
  Result update_histories(const SensorFrame& frame, SensorsNow* out_sensors);
  // 2. The features of the sensors' histories at time_s into `raw`, standardised into
  //    `standardised`.
  Result compute_features(double time_s, std::span<const SensorSample> now);
  // The feature dimensions of the live sensors (written into masked_dims).
  std::span<const std::uint16_t> live_dimensions(std::uint32_t live);
  // 3. Keeps the last frame's neighbours in `previous` and finds this frame's into `neighbours`:
  //    the kd-tree when every sensor is live, else the exact scan over live_dims.
  Result find_neighbours(bool all_live, std::span<const std::uint16_t> live_dims, const SearchPlan& plan);
  // 4. The base pose with the model's rotations: the global model, or the local model on the
  //    training set; then blended toward the base pose when the database is far.
  Result predict_pose(std::uint32_t live, std::span<const SensorSample> now, std::span<const std::uint16_t> live_dims,
                      const SearchPlan& plan, float nearest_distance_sq, Pose* pose, ModelOutcome* out_outcome);
  // 4a. training_poses and training_distances (over live_dims) from the neighbours and the
  //     previous frame's (duplicates dropped), or the global subsample; returns their count.
  int gather_training_set(std::span<const std::uint16_t> live_dims);
  // 4b. The local regression on the m training samples; writes the output joints of *pose.
  Result fit_local_model(int m, int k, std::uint32_t live, std::span<const SensorSample> now, Pose* pose,
                         bool* out_fell_back);
  // 4c. The regression's query, inputs and outputs (quaternions sign-aligned to the first
  //     sample's, which out_reference receives per output joint) and the input dimension.
  Result fill_training_rows(int m, std::uint32_t live, std::span<const SensorSample> now, std::span<Quat> out_reference,
                            int* out_din);
  // 4d. Far from the database: toward the base pose, which IK then bends onto the sensors;
  //     sets far_weight (0: the model's pose, 1: the base pose).
  void blend_toward_base_pose(float nearest_distance_sq, Pose* pose);
  // This frame's share of the base pose (4d); the limb swivels move toward IK only's by as much.
  float far_weight = 0.0f;
  // 5. The root joint from the reference sensor (sample `reference`).
  Result place_root(const SensorSample& reference, Pose* pose);
  // 5a. The torso lean (ReconstructorConfig::torso_align_prior): turn_torso with the hands,
  //     then with the reach, each when its prior is not negative.
  Result lean_torso(std::uint32_t live, std::span<const SensorSample> now, Pose* pose);
  // 5b. Turns *pose's torso_pivot (world frame, about its joint) by the shrunk rotation carrying
  //     the live arms' hands onto their sensors (reach false) or their shoulders beyond reach
  //     toward them (reach true).
  Result turn_torso(std::uint32_t live, std::span<const SensorSample> now, bool reach, float prior, Pose* pose);
  // 7. Two-bone IK of the live limbs onto their sensors, then the spine sensors' rotations.
  Result solve_limbs(std::uint32_t live, std::span<const SensorSample> now, Pose* pose);
  // 7a. The IK pole of a limb whose swivel comes from its end sensor; may run FK of `pose` into
  //     `world` (then sets *world_current).
  Result limb_pole(int sensor, std::span<const SensorSample> now, const Pose& pose, bool* world_current,
                   TwoBoneIkOptions* options);
};

Reconstructor::Reconstructor() = default;
Reconstructor::~Reconstructor() = default;

const Skeleton& Reconstructor::skeleton() const { return state_->skeleton; }
const SensorSet& Reconstructor::sensor_set() const { return state_->sensor_set; }
const ReconstructorConfig& Reconstructor::config() const { return state_->config; }

Result Reconstructor::State::learn_limb_swivels(const BlobView& database, const ReconstructorConfig& settings) {
  const std::span<Transform> joints(world.data(), static_cast<std::size_t>(skeleton.joint_count()));
  if (Result r = ForwardKinematicsJob{&skeleton, &base_pose, joints}.run(); failed(r)) return r;
  const float pelvis_height = joints[0].translation.y();  // the skeleton root's
  bool any = false;
  for (int i = first_limb_sensor(); i < sensor_set.count; ++i) {
    const auto k = static_cast<std::size_t>(i);
    if (!has_limb[k]) continue;
    const bool leg = joints[static_cast<std::size_t>(limbs[k].end)].translation.y() < pelvis_height;
    arm[k] = !leg;
    limb_swivel[k] = leg ? settings.leg_swivel : settings.arm_swivel;
    const MethodSwivelWeight own = method_swivel_weight(settings.method);
    const float configured = leg ? settings.leg_swivel_weight : settings.arm_swivel_weight;
    swivel_weight[k] = settings.method == ReconstructionMethod::kIkOnly ? 1.0f
                       : configured >= 0.0f                             ? configured
                       : leg                                            ? own.leg
                                                                        : own.arm;
    // The same side, without the blend; the far-from-database blend still needs the learnt side.
    if (swivel_weight[k] == 0.0f && !settings.far_blend_enabled()) limb_swivel[k] = LimbSwivel::kKeepPose;
    any = any || limb_swivel[k] == LimbSwivel::kFromEndSensor;
  }
  if (!any) return Result::ok;
  // The mean side of the mid joint off the root-end axis, in the end joint's frame, over an
  // even subsample of the database; bent poses only (a straight limb has no side).
  constexpr std::uint32_t kSamples = 4000;
  std::array<Vec3, kMaxSensors> sum{};
  sum.fill(Vec3::Zero());
  // The side model's normal equations (start-up only; about 10 KB).
  using Normal = Eigen::Matrix<double, kSwivelFeatures, kSwivelFeatures>;
  using Moment = Eigen::Matrix<double, kSwivelFeatures, 3>;
  std::array<Normal, kMaxSensors> normal;
  std::array<Moment, kMaxSensors> moment;
  normal.fill(Normal::Zero());
  moment.fill(Moment::Zero());
  const bool fit_model = reference_on_root;
  const std::uint32_t n = database.pose_count();
  const std::uint32_t samples = std::min(n, kSamples);
  Pose pose;
  for (std::uint32_t q = 0; q < samples; ++q) {
    const auto index = static_cast<std::uint32_t>((std::uint64_t{q} * n) / samples);
    if (failed(database.load_pose(index, &pose)) || failed(ForwardKinematicsJob{&skeleton, &pose, joints}.run()))
      continue;
    for (int i = first_limb_sensor(); i < sensor_set.count; ++i) {
      const auto k = static_cast<std::size_t>(i);
      if (!has_limb[k] || limb_swivel[k] != LimbSwivel::kFromEndSensor) continue;
      const Vec3 a = joints[static_cast<std::size_t>(limbs[k].root)].translation;
      const Vec3 b = joints[static_cast<std::size_t>(limbs[k].mid)].translation;
      const Transform& end = joints[static_cast<std::size_t>(limbs[k].end)];
      const Vec3 axis = end.translation - a;
      const float length = axis.norm();
      if (!(length > 1e-4f)) continue;
      const Vec3 u = axis / length;
      const Vec3 side = (b - a) - u * u.dot(b - a);
      if (side.norm() < 0.02f * length) continue;
      const Vec3 side_in_end = end.rotation.conjugate() * side.normalized();
      sum[k] += side_in_end;
      if (fit_model) {
        const Transform& reference = joints[static_cast<std::size_t>(sensor_set.sensors[0].joint)];
        const Eigen::Matrix<double, kSwivelFeatures, 1> phi = swivel_features(reference, end).cast<double>();
        normal[k] += phi * phi.transpose();
        moment[k] += phi * side_in_end.cast<double>().transpose();
      }
    }
  }
  for (int i = first_limb_sensor(); i < sensor_set.count; ++i) {
    const auto k = static_cast<std::size_t>(i);
    if (limb_swivel[k] != LimbSwivel::kFromEndSensor) continue;
    if (sum[k].norm() > 1e-3f) {
      swivel_in_end[k] = sum[k].normalized();
      if (fit_model) {
        // Ridge-regularised least squares (1e-3 of the mean diagonal), so that a feature the
        // database never varies cannot blow up.
        Normal a = normal[k];
        a.diagonal().array() += 1e-3 * a.trace() / kSwivelFeatures;
        swivel_model[k] = a.ldlt().solve(moment[k]).cast<float>();
        has_swivel_model[k] = swivel_model[k].allFinite();
      }
    } else {
      limb_swivel[k] = LimbSwivel::kKeepPose;  // no bent pose to learn from
    }
  }
  return Result::ok;
}

Result Reconstructor::init(const BlobView& blob, const ReconstructorConfig& config) {
  if (!blob.valid() || !config.validate()) return Result::invalid_argument;
  auto s = std::make_unique<State>();
  s->blob = &blob;
  s->config = config;
  if (Result r = blob.load_skeleton(&s->skeleton); failed(r)) return r;
  if (Result r = blob.load_sensor_set(&s->sensor_set); failed(r)) return r;
  if (blob.has_calibration_pose()) {
    if (Result r = blob.load_calibration_pose(&s->base_pose); failed(r)) return r;
  } else {
    s->base_pose = Pose::rest(s->skeleton);
  }
  // Constant joints keep the database's constant rotation.
  const auto animated = blob.animated_joints();
  for (int j = 0; j < s->skeleton.joint_count(); ++j) {
    const auto& rec = animated[static_cast<std::size_t>(j)];
    if (rec.slot < 0) {
      const auto& c = rec.constant_rotation;
      s->base_pose.local_rotations[static_cast<std::size_t>(j)] = Quat(c[0], c[1], c[2], c[3]);
    } else if (j != 0) {
      s->output_joints[static_cast<std::size_t>(s->output_joint_count++)] = static_cast<JointIndex>(j);
    }
  }
  if (4 * s->output_joint_count > kMaxRegressionOutput) return Result::capacity_exceeded;
  const auto clips = blob.clips();
  s->dt_s = config.feature_dt_s > 0.0f ? config.feature_dt_s : 1.0f / clips[0].rate_hz;
  s->feature_dimension = s->sensor_set.feature_dimension();
  int d = 0;
  for (int t = 0; t < kFeatureTermCount; ++t) {
    const auto term = static_cast<FeatureTerm>(t);
    if (!(s->sensor_set.weights[term] > 0.0f)) continue;
    for (int sensor = 0; sensor < s->sensor_set.count; ++sensor) {
      for (int c = 0; c < feature_term_width(term); ++c) {
        s->sensor_of_dimension[static_cast<std::size_t>(d++)] = static_cast<std::uint8_t>(sensor);
      }
    }
  }
  s->all_sensors = (1u << s->sensor_set.count) - 1u;
  s->reference_on_root = s->sensor_set.sensors[0].joint == 0;
  for (int i = s->first_limb_sensor(); i < s->sensor_set.count; ++i) {
    const auto k = static_cast<std::size_t>(i);
    s->has_limb[k] = succeeded(limb_chain_from_end(s->skeleton, s->sensor_set.sensors[k].joint, &s->limbs[k]));
  }
  if (Result r = s->learn_limb_swivels(blob, config); failed(r)) return r;
  // The torso pivot: the root's child on every arm's way to the root (none without a pelvis
  // sensor, or when arms hang from different children).
  for (int i = s->first_limb_sensor(); i < s->sensor_set.count && s->reference_on_root; ++i) {
    const auto k = static_cast<std::size_t>(i);
    if (!s->has_limb[k] || !s->arm[k]) continue;
    JointIndex j = s->limbs[k].root;
    while (j > 0 && s->skeleton.parent(j) > 0) j = s->skeleton.parent(j);
    if (j <= 0 || (s->torso_pivot != kNoJoint && s->torso_pivot != j)) {
      s->torso_pivot = kNoJoint;
      break;
    }
    s->torso_pivot = j;
  }
  {
    std::array<int, kMaxSensors> depth{};
    for (int i = 0; i < s->sensor_set.count; ++i) {
      s->ik_order[static_cast<std::size_t>(i)] = i;
      for (JointIndex j = s->limbs[static_cast<std::size_t>(i)].root; s->has_limb[static_cast<std::size_t>(i)] && j > 0;
           j = s->skeleton.parent(j)) {
        ++depth[static_cast<std::size_t>(i)];
      }
    }
    const auto is_ancestor = [&](JointIndex a, JointIndex j) {
      for (; j >= 0; j = s->skeleton.parent(j)) {
        if (j == a) return true;
      }
      return false;
    };
    for (int i = s->first_limb_sensor(); i < s->sensor_set.count; ++i) {
      const auto k = static_cast<std::size_t>(i);
      for (int o = s->first_limb_sensor(); o < s->sensor_set.count && s->has_limb[k]; ++o) {
        const auto ko = static_cast<std::size_t>(o);
        if (o != i && s->has_limb[ko] && is_ancestor(s->limbs[k].root, s->limbs[ko].root)) s->spine_sensor[k] = true;
      }
    }
    std::stable_sort(s->ik_order.begin(), s->ik_order.begin() + s->sensor_set.count, [&](int a, int b) {
      return depth[static_cast<std::size_t>(a)] < depth[static_cast<std::size_t>(b)];
    });
  }
  // The global model's training set: an even subsample of the whole database.
  const std::uint32_t n = blob.pose_count();
  s->global_count = static_cast<int>(std::min<std::uint32_t>(n, kMaxTrainingSamples));
  for (int i = 0; i < s->global_count; ++i) {
    s->global_poses[static_cast<std::size_t>(i)] =
        static_cast<std::uint32_t>((static_cast<std::uint64_t>(i) * n) / static_cast<std::uint64_t>(s->global_count));
  }
  s->scratch = std::make_unique<LocalRegressionScratch>();
  if (config.method == ReconstructionMethod::kGlobalKernelRidge) {
    if (!blob.has_global_model()) return Result::not_found;
    s->global_scratch = std::make_unique<GlobalPoseModelScratch>();
  }
  if (Result r = s->filter.set_options(config.filter); failed(r)) return r;
  s->input_filters.fill(SensorFilter(config.input_filter_options));
  state_ = std::move(s);
  return Result::ok;
}

void Reconstructor::reset() {
  if (!state_) return;
  state_->history = {};
  state_->neighbour_count = state_->previous_count = 0;
  state_->filter.reset();
  for (SensorFilter& f : state_->input_filters) f.reset();
}

namespace {

// Writes the heading-frame position and quaternion of every live sensor's joint: 7 numbers per
// sensor, quaternions in the hemisphere of reference (when given). Returns the count written.
int sensor_inputs(const SensorSet& set, std::uint32_t live, std::span<const SensorSample> samples,
                  const Quat* reference, float* out) {
  const Transform heading = world_from_heading(samples[0], set.pelvis_forward_local);
  const Quat heading_from_world = heading.rotation.conjugate();
  int n = 0, sensor_slot = 0;
  for (int i = 0; i < set.count; ++i) {
    if ((live & (1u << i)) == 0) continue;
    const SensorSample& s = samples[static_cast<std::size_t>(i)];
    const Vec3 p = heading_from_world * (s.position - heading.translation);
    Quat q = heading_from_world * s.orientation;
    if (reference != nullptr) q = same_hemisphere(q, reference[sensor_slot]);
    out[n++] = p.x();
    out[n++] = p.y();
    out[n++] = p.z();
    out[n++] = q.w();
    out[n++] = q.x();
    out[n++] = q.y();
    out[n++] = q.z();
    ++sensor_slot;
  }
  return n;
}

}  // namespace

// ---- the stages of step(), in order ----------------------------------------------------------

Result Reconstructor::State::update_histories(const SensorFrame& frame, SensorsNow* out_sensors) {
  const std::uint32_t enabled = config.enabled_sensors & all_sensors;
  SensorsNow& s = *out_sensors;
  for (int i = 0; i < sensor_set.count; ++i) {
    const auto k = static_cast<std::size_t>(i);
    const std::uint32_t bit = 1u << i;
    if ((enabled & bit) == 0) continue;
    SensorHistory& h = history[k];
    if ((frame.tracked & bit) != 0) {
      SensorSample sample = frame.samples[k];
      if (config.input_filter) {
        if (Result r = input_filters[k].update(frame.time_s, frame.samples[k], &sample); failed(r)) return r;
      }
      h.push_tracked(frame.time_s, sample);
      s.live |= bit;
    } else if (h.ever_tracked && (frame.time_s - h.last_tracked_time <= config.bridge_s || i == 0)) {
      // The pelvis is never dropped: past the bridge it holds its last prediction.
      const double t = i == 0 ? std::min(frame.time_s, h.last_tracked_time + config.bridge_s) : frame.time_s;
      h.push(frame.time_s, h.predict(t));
      s.live |= bit;
      s.predicted |= bit;
    } else {
      s.lost |= bit;
    }
    if (h.count > 0) s.now[k] = h.sample[static_cast<std::size_t>(h.newest)];
  }
  return Result::ok;
}

Result Reconstructor::State::compute_features(double time_s, std::span<const SensorSample> now) {
  std::array<SensorSample, kMaxSensors> before{}, before2{};
  for (int i = 0; i < sensor_set.count; ++i) {
    const auto k = static_cast<std::size_t>(i);
    if (history[k].count == 0) {
      before[k] = before2[k] = now[k];
      continue;
    }
    before[k] = history[k].at(time_s - dt_s);
    before2[k] = history[k].at(time_s - 2.0 * dt_s);
  }
  const auto n_sensors = static_cast<std::size_t>(sensor_set.count);
  const auto dims = static_cast<std::size_t>(feature_dimension);
  SensorFeatureJob features{&sensor_set, now.first(n_sensors), {before.data(), n_sensors}, {before2.data(), n_sensors},
                            dt_s,        {raw.data(), dims}};
  if (Result r = features.run(); failed(r)) return r;
  return blob->standardise({raw.data(), dims}, {standardised.data(), dims});
}

std::span<const std::uint16_t> Reconstructor::State::live_dimensions(std::uint32_t live) {
  int count = 0;
  for (int d = 0; d < feature_dimension; ++d) {
    if ((live & (1u << sensor_of_dimension[static_cast<std::size_t>(d)])) != 0) {
      masked_dims[static_cast<std::size_t>(count++)] = static_cast<std::uint16_t>(d);
    }
  }
  return {masked_dims.data(), static_cast<std::size_t>(count)};
}

Result Reconstructor::State::find_neighbours(bool all_live, std::span<const std::uint16_t> live_dims,
                                             const SearchPlan& plan) {
  std::swap(neighbours, previous);
  previous_count = neighbour_count;
  neighbour_count = 0;
  if (!plan.search) return Result::ok;
  const std::span<const float> features{standardised.data(), static_cast<std::size_t>(feature_dimension)};
  const std::span<Neighbour> found{neighbours.data(), static_cast<std::size_t>(plan.k)};
  int count = 0;
  if (all_live) {
    KnnSearchJob search{blob,
                        features,
                        plan.k,
                        plan.global_model ? 0.0f : config.knn_epsilon,
                        plan.global_model ? config.confidence_max_leaves : config.knn_max_leaves,
                        found,
                        &count};
    if (Result r = search.run(); failed(r)) return r;
  } else {
    BruteForceKnnJob scan{blob, features, plan.k, found, &count, live_dims};
    if (Result r = scan.run(); failed(r)) return r;
  }
  neighbour_count = count;
  return Result::ok;
}

int Reconstructor::State::gather_training_set(std::span<const std::uint16_t> live_dims) {
  const auto distance_of = [&](std::uint32_t pose) {
    return masked_feature_distance_sq(blob->feature_row(blob->inverse_permutation()[pose]), standardised.data(),
                                      live_dims);
  };
  int m = 0;
  if (config.method == ReconstructionMethod::kGlobalKernelCca) {
    for (int i = 0; i < global_count; ++i) {
      const std::uint32_t p = global_poses[static_cast<std::size_t>(i)];
      training_poses[static_cast<std::size_t>(m)] = p;
      training_distances[static_cast<std::size_t>(m)] = distance_of(p);
      ++m;
    }
    return m;
  }
  for (int i = 0; i < neighbour_count; ++i) {
    training_poses[static_cast<std::size_t>(m)] = neighbours[static_cast<std::size_t>(i)].pose;
    training_distances[static_cast<std::size_t>(m)] = neighbours[static_cast<std::size_t>(i)].distance_sq;
    ++m;
  }
  if (!config.include_previous_neighbours) return m;
  for (int i = 0; i < previous_count; ++i) {
    const std::uint32_t p = previous[static_cast<std::size_t>(i)].pose;
    bool duplicate = false;
    for (int j = 0; j < m && !duplicate; ++j) duplicate = training_poses[static_cast<std::size_t>(j)] == p;
    if (duplicate) continue;
    training_poses[static_cast<std::size_t>(m)] = p;
    training_distances[static_cast<std::size_t>(m)] = distance_of(p);
    ++m;
  }
  return m;
}

Result Reconstructor::State::fill_training_rows(int m, std::uint32_t live, std::span<const SensorSample> now,
                                                std::span<Quat> out_reference, int* out_din) {
  const auto n_sensors = static_cast<std::size_t>(sensor_set.count);
  // Query inputs, and the quaternion references of the sensors (the query's own).
  const int din = sensor_inputs(sensor_set, live, now.first(n_sensors), nullptr, query.data());
  const int dout = 4 * output_joint_count;
  std::array<Quat, kMaxSensors> reference{};
  for (int i = 0; i < din / 7; ++i) {
    const float* q = &query[static_cast<std::size_t>(7 * i + 3)];
    reference[static_cast<std::size_t>(i)] = Quat(q[0], q[1], q[2], q[3]);
  }
  std::array<SensorSample, kMaxSensors> db_samples{};
  for (int i = 0; i < m; ++i) {
    const std::uint32_t p = training_poses[static_cast<std::size_t>(i)];
    Pose db;
    db.joint_count = 0;
    if (Result r = blob->load_pose(p, &db); failed(r)) return r;
    ForwardKinematicsJob fk{&skeleton, &db, {world.data(), static_cast<std::size_t>(skeleton.joint_count())}};
    if (Result r = fk.run(); failed(r)) return r;
    for (int j = 0; j < sensor_set.count; ++j) {
      const Transform& t = world[static_cast<std::size_t>(sensor_set.sensors[static_cast<std::size_t>(j)].joint)];
      db_samples[static_cast<std::size_t>(j)] = {t.translation, t.rotation};
    }
    (void)sensor_inputs(sensor_set, live, {db_samples.data(), n_sensors}, reference.data(),
                        &inputs[static_cast<std::size_t>(i * din)]);
    float* y = &outputs[static_cast<std::size_t>(i * dout)];
    for (int o = 0; o < output_joint_count; ++o) {
      Quat q = db.local_rotations[static_cast<std::size_t>(output_joints[static_cast<std::size_t>(o)])];
      if (i == 0) out_reference[static_cast<std::size_t>(o)] = q;
      q = same_hemisphere(q, out_reference[static_cast<std::size_t>(o)]);
      y[4 * o + 0] = q.w();
      y[4 * o + 1] = q.x();
      y[4 * o + 2] = q.y();
      y[4 * o + 3] = q.z();
    }
  }
  *out_din = din;
  return Result::ok;
}

Result Reconstructor::State::fit_local_model(int m, int k, std::uint32_t live, std::span<const SensorSample> now,
                                             Pose* pose, bool* out_fell_back) {
  std::array<Quat, kMaxJoints> output_reference{};
  int din = 0;
  if (Result r = fill_training_rows(m, live, now, output_reference, &din); failed(r)) return r;
  const int dout = 4 * output_joint_count;
  LocalRegressionConfig rc = config.regression;
  switch (config.method) {
    case ReconstructionMethod::kNearest: rc.method = RegressionMethod::kNearest; break;
    case ReconstructionMethod::kBlend: rc.method = RegressionMethod::kBlend; break;
    case ReconstructionMethod::kLocalLinear: rc.method = RegressionMethod::kLocalLinear; break;
    default: rc.method = RegressionMethod::kKernelCca; break;
  }
  if (rc.method == RegressionMethod::kBlend && rc.blend_count == 0) rc.blend_count = std::min(m, k);
  LocalRegressionInfo info;
  const bool global = config.method == ReconstructionMethod::kGlobalKernelCca;
  LocalRegressionJob job{rc,
                         {inputs.data(), static_cast<std::size_t>(m * din)},
                         {outputs.data(), static_cast<std::size_t>(m * dout)},
                         global ? std::span<const float>{}
                                : std::span<const float>{training_distances.data(), static_cast<std::size_t>(m)},
                         m,
                         din,
                         dout,
                         {query.data(), static_cast<std::size_t>(din)},
                         {prediction.data(), static_cast<std::size_t>(dout)},
                         scratch.get(),
                         &info};
  if (Result r = job.run(); failed(r)) return r;
  *out_fell_back = info.fallback != RegressionFallback::kNone;
  for (int o = 0; o < output_joint_count; ++o) {
    const float* q = &prediction[static_cast<std::size_t>(4 * o)];
    Quat rotation(q[0], q[1], q[2], q[3]);
    const float norm = rotation.norm();
    rotation = norm > 1e-6f && std::isfinite(norm) ? Quat(rotation.coeffs() / norm)
                                                   : output_reference[static_cast<std::size_t>(o)];
    pose->local_rotations[static_cast<std::size_t>(output_joints[static_cast<std::size_t>(o)])] = rotation;
  }
  return Result::ok;
}

void Reconstructor::State::blend_toward_base_pose(float nearest_distance_sq, Pose* pose) {
  far_weight = 0.0f;
  if (!config.far_blend_enabled() || config.method == ReconstructionMethod::kIkOnly ||
      !(nearest_distance_sq > config.far_start)) {
    return;
  }
  const float w = std::min(1.0f, (nearest_distance_sq - config.far_start) / (config.far_end - config.far_start));
  far_weight = w;
  for (int j = 1; j < skeleton.joint_count(); ++j) {
    Quat& q = pose->local_rotations[static_cast<std::size_t>(j)];
    q = q.slerp(w, base_pose.local_rotations[static_cast<std::size_t>(j)]).normalized();
  }
}

Result Reconstructor::State::predict_pose(std::uint32_t live, std::span<const SensorSample> now,
                                          std::span<const std::uint16_t> live_dims, const SearchPlan& plan,
                                          float nearest_distance_sq, Pose* pose, ModelOutcome* out_outcome) {
  *pose = base_pose;
  ModelOutcome outcome;
  if (plan.global_model) {
    const auto stride = static_cast<std::size_t>(blob->feature_stride());
    GlobalPoseModelJob job{&blob->global_model(), {standardised.data(), stride}, global_scratch.get(), pose};
    if (Result r = job.run(); failed(r)) return r;
  } else if (config.method != ReconstructionMethod::kIkOnly) {
    outcome.training_count = gather_training_set(live_dims);
  }
  if (outcome.training_count > 0) {
    if (Result r = fit_local_model(outcome.training_count, plan.k, live, now, pose, &outcome.fell_back); failed(r)) {
      return r;
    }
  }
  blend_toward_base_pose(nearest_distance_sq, pose);
  *out_outcome = outcome;
  return Result::ok;
}

Result Reconstructor::State::place_root(const SensorSample& reference, Pose* pose) {
  if (reference_on_root) {
    pose->local_translations[0] = reference.position;
    pose->local_rotations[0] = reference.orientation.normalized();
    return Result::ok;
  }
  const std::span<Transform> joints(world.data(), static_cast<std::size_t>(skeleton.joint_count()));
  pose->local_translations[0] = Vec3::Zero();
  pose->local_rotations[0] = base_pose.local_rotations[0];
  if (Result r = ForwardKinematicsJob{&skeleton, pose, joints}.run(); failed(r)) return r;
  const Transform& joint = joints[static_cast<std::size_t>(sensor_set.sensors[0].joint)];
  Transform placed = world_from_heading({joint.translation, joint.rotation}, sensor_set.pelvis_forward_local);
  Transform measured = world_from_heading(reference, sensor_set.pelvis_forward_local);
  placed.translation.y() = joint.translation.y();  // the joint itself, not its floor point
  measured.translation.y() = reference.position.y();
  const Transform root = measured * placed.inverse() * Transform{pose->local_rotations[0], Vec3::Zero()};
  pose->local_translations[0] = root.translation;
  pose->local_rotations[0] = root.rotation.normalized();
  return Result::ok;
}

Result Reconstructor::State::lean_torso(std::uint32_t live, std::span<const SensorSample> now, Pose* pose) {
  if (torso_pivot == kNoJoint || config.method == ReconstructionMethod::kIkOnly) return Result::ok;
  if (config.torso_align_prior >= 0.0f) {
    if (Result r = turn_torso(live, now, false, config.torso_align_prior, pose); failed(r)) return r;
  }
  if (config.torso_reach_prior >= 0.0f) {
    if (Result r = turn_torso(live, now, true, config.torso_reach_prior, pose); failed(r)) return r;
  }
  return Result::ok;
}

Result Reconstructor::State::turn_torso(std::uint32_t live, std::span<const SensorSample> now, bool reach, float prior,
                                        Pose* pose) {
  const std::span<Transform> joints(world.data(), static_cast<std::size_t>(skeleton.joint_count()));
  if (Result r = ForwardKinematicsJob{&skeleton, pose, joints}.run(); failed(r)) return r;
  const Vec3 pivot = joints[static_cast<std::size_t>(torso_pivot)].translation;
  const auto at = [&](JointIndex j) { return joints[static_cast<std::size_t>(j)].translation; };
  // Cross-covariance of the model's points (relative to the pivot) with where they should be.
  Eigen::Matrix3f h = Eigen::Matrix3f::Zero();
  float scale_sq = 0.0f;
  for (int i = first_limb_sensor(); i < sensor_set.count; ++i) {
    const auto k = static_cast<std::size_t>(i);
    if (!has_limb[k] || !arm[k] || spine_sensor[k] || (live & (1u << i)) == 0) continue;
    const Vec3 shoulder = at(limbs[k].root), elbow = at(limbs[k].mid), hand = at(limbs[k].end);
    Vec3 from = hand - pivot, to = now[k].position - pivot;
    if (reach) {
      const float length = (elbow - shoulder).norm() + (hand - elbow).norm();
      const Vec3 toward = now[k].position - shoulder;
      const float beyond = toward.norm() - length;
      from = shoulder - pivot;
      to = beyond > 0.0f ? Vec3(from + toward.normalized() * beyond) : from;
    }
    h += from * to.transpose();
    scale_sq += (shoulder - pivot).squaredNorm();
  }
  if (!(scale_sq > 0.0f)) return Result::ok;  // no live arm
  h += prior * scale_sq * Eigen::Matrix3f::Identity();
  // The rotation maximising trace(R h) (Kabsch), proper.
  const Eigen::JacobiSVD<Eigen::Matrix3f> svd(h, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3f sign = Eigen::Matrix3f::Identity();
  if ((svd.matrixV() * svd.matrixU().transpose()).determinant() < 0.0f) sign(2, 2) = -1.0f;
  const Eigen::Matrix3f best = svd.matrixV() * sign * svd.matrixU().transpose();
  Vec3 turn = rotation_log(Quat(best).normalized());
  const float most = config.torso_max_turn_deg * (std::numbers::pi_v<float> / 180.0f);
  if (!turn.allFinite()) return Result::ok;
  if (turn.norm() > most) turn *= most / turn.norm();
  turn *= 1.0f - far_weight;  // far from the database: toward IK only's pose
  const Quat parent = joints[static_cast<std::size_t>(skeleton.parent(torso_pivot))].rotation;
  const Quat turned = rotation_exp(turn) * joints[static_cast<std::size_t>(torso_pivot)].rotation;
  pose->local_rotations[static_cast<std::size_t>(torso_pivot)] = (parent.conjugate() * turned).normalized();
  return Result::ok;
}

Result Reconstructor::State::limb_pole(int sensor, std::span<const SensorSample> now, const Pose& pose,
                                       bool* world_current, TwoBoneIkOptions* options) {
  const auto kk = static_cast<std::size_t>(sensor);
  options->swivel = SwivelSource::kPoleDirection;
  // The learnt side for this end pose, or the database's mean side (no model, or the model
  // gives no direction).
  Vec3 side = swivel_in_end[kk];
  if (has_swivel_model[kk]) {
    const Transform reference{now[0].orientation, now[0].position};
    const Transform end{now[kk].orientation, now[kk].position};
    const Vec3 learnt = swivel_model[kk].transpose() * swivel_features(reference, end);
    if (learnt.norm() > 1e-3f) side = learnt.normalized();
  }
  options->pole = now[kk].orientation * side;
  // Far from the database the pose goes toward the base pose, and the swivel toward IK only's (1).
  const float weight = swivel_weight[kk] + (1.0f - swivel_weight[kk]) * far_weight;
  if (!(weight < 1.0f)) return Result::ok;
  // Blend with the side the pose before IK has, both perpendicular to root -> target.
  const std::span<Transform> joints(world.data(), static_cast<std::size_t>(skeleton.joint_count()));
  if (!*world_current) {
    if (Result r = ForwardKinematicsJob{&skeleton, &pose, joints}.run(); failed(r)) return r;
    *world_current = true;
  }
  const Vec3 root = joints[static_cast<std::size_t>(limbs[kk].root)].translation;
  const Vec3 axis = now[kk].position - root;
  if (!(axis.norm() > 1e-4f)) return Result::ok;
  const Vec3 u = axis.normalized();
  const auto perpendicular = [&](const Vec3& v) -> Vec3 {
    const Vec3 p = v - u * u.dot(v);
    return p.norm() > 1e-6f ? Vec3(p.normalized()) : Vec3::Zero();
  };
  const Vec3 from_pose = perpendicular(joints[static_cast<std::size_t>(limbs[kk].mid)].translation - root);
  const Vec3 blended = weight * perpendicular(options->pole) + (1.0f - weight) * from_pose;
  if (blended.norm() > 1e-4f) options->pole = blended;
  return Result::ok;
}

Result Reconstructor::State::solve_limbs(std::uint32_t live, std::span<const SensorSample> now, Pose* pose) {
  LimbTargetList targets;
  const std::span<Transform> joints(world.data(), static_cast<std::size_t>(skeleton.joint_count()));
  bool world_current = false;
  for (int n = 0; n < sensor_set.count; ++n) {
    const int i = ik_order[static_cast<std::size_t>(n)];
    const auto kk = static_cast<std::size_t>(i);
    if (i < first_limb_sensor() || (live & (1u << i)) == 0 || !has_limb[kk] || spine_sensor[kk]) continue;
    TwoBoneIkOptions options = config.ik_options;
    if (limb_swivel[kk] == LimbSwivel::kFromEndSensor) {
      if (Result r = limb_pole(i, now, *pose, &world_current, &options); failed(r)) return r;
    }
    (void)targets.add({limbs[kk], now[kk].position, now[kk].orientation, options});
  }
  if (targets.count > 0) {
    // The swivel blend above may already have run FK of this very pose into world.
    MultiLimbIkJob ik{&skeleton, pose, &targets, joints, world_current, {}};
    if (Result r = ik.run(); failed(r)) return r;
    world_current = true;  // every solve leaves world matching the pose
  }
  // Spine sensors: the joint takes the sensor's world rotation (its parent's world after IK).
  for (int i = first_limb_sensor(); i < sensor_set.count; ++i) {
    const auto kk = static_cast<std::size_t>(i);
    if (!spine_sensor[kk] || (live & (1u << i)) == 0) continue;
    if (!world_current) {
      if (Result r = ForwardKinematicsJob{&skeleton, pose, joints}.run(); failed(r)) return r;
      world_current = true;
    }
    const JointIndex joint = limbs[kk].end;
    const Quat parent = joints[static_cast<std::size_t>(skeleton.parent(joint))].rotation;
    pose->local_rotations[static_cast<std::size_t>(joint)] = (parent.conjugate() * now[kk].orientation).normalized();
  }
  return Result::ok;
}

// ---- the frame -------------------------------------------------------------------------------

Result Reconstructor::step(const SensorFrame& frame, ReconstructedFrame* out) {
  if (!state_ || out == nullptr) return Result::invalid_argument;
  State& s = *state_;
  const ReconstructorConfig& cfg = s.config;
  const auto start = Clock::now();
  const auto n_sensors = static_cast<std::size_t>(s.sensor_set.count);

  // 1. Histories, bridging, liveness.
  SensorsNow sensors;
  if (Result r = s.update_histories(frame, &sensors); failed(r)) return r;
  if ((sensors.live & 1u) == 0) return Result::invalid_argument;  // the pelvis was never tracked
  const std::span<const SensorSample> now{sensors.now.data(), n_sensors};

  // 2. Features of every sensor (lost ones are masked out of the search below).
  const auto t_features = Clock::now();
  if (Result r = s.compute_features(frame.time_s, now); failed(r)) return r;
  out->times.features_us = micros_since(t_features);

  // 3. k nearest neighbours over the live sensors. The global model needs every sensor; without
  // one, this frame takes the local KCCA path.
  const auto t_knn = Clock::now();
  const bool all_live = sensors.live == s.all_sensors;
  const std::span<const std::uint16_t> live_dims = s.live_dimensions(sensors.live);
  SearchPlan plan;
  plan.global_model = cfg.method == ReconstructionMethod::kGlobalKernelRidge && all_live;
  plan.k = plan.global_model ? 1 : cfg.k;
  plan.search = cfg.method != ReconstructionMethod::kIkOnly && !(plan.global_model && !cfg.confidence_search);
  if (Result r = s.find_neighbours(all_live, live_dims, plan); failed(r)) return r;
  out->times.knn_us = micros_since(t_knn);
  out->nearest_distance_sq =
      s.neighbour_count > 0 ? s.neighbours[0].distance_sq : std::numeric_limits<float>::infinity();

  // 4. The model's prediction (global, or local on a training set), far poses toward the T-pose.
  const auto t_model = Clock::now();
  Pose& pose = s.work;
  ModelOutcome model;
  if (Result r = s.predict_pose(sensors.live, now, live_dims, plan, out->nearest_distance_sq, &pose, &model);
      failed(r)) {
    return r;
  }
  out->regression_fell_back = model.fell_back;
  out->neighbours = model.training_count;
  out->times.model_us = micros_since(t_model);

  // 5. Root from the pelvis sensor, or placed so that the predicted pose's reference joint lies
  // at the reference sensor, turned to its heading (yaw only: the root keeps the base pose's tilt).
  const auto t_pose = Clock::now();
  if (Result r = s.place_root(now[0], &pose); failed(r)) return r;
  if (Result r = s.lean_torso(sensors.live, now, &pose); failed(r)) return r;
  out->times.pose_us = micros_since(t_pose);

  // 6. Temporal filter.
  const auto t_filter = Clock::now();
  if (cfg.temporal_filter) {
    if (Result r = s.filter.run(pose, &pose); failed(r)) return r;
  }
  out->times.filter_us = micros_since(t_filter);

  // 7. Limbs onto their sensors.
  const auto t_ik = Clock::now();
  if (cfg.ik) {
    if (Result r = s.solve_limbs(sensors.live, now, &pose); failed(r)) return r;
  }
  out->times.ik_us = micros_since(t_ik);

  out->pose = pose;
  out->live = sensors.live;
  out->predicted = sensors.predicted;
  out->lost = sensors.lost;
  out->times.total_us = micros_since(start);
  return Result::ok;
}

}  // namespace sparsecap
