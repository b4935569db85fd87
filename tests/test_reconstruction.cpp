// The reconstruction pipeline end to end on real clips with perfect sensors: every method runs,
// the data-driven methods beat IK only on joint rotations, IK pins the end effectors, the right
// hand alone places the body, and eval's lag measures delay.
#include <doctest/doctest.h>

#include <cmath>
#include <limits>
#include <map>

#include "sparsecap/bake/bake.h"
#include "sparsecap/bake/motion_ops.h"
#include "sparsecap/core/blob.h"
#include "sparsecap/eval/evaluate.h"
#include "sparsecap/eval/sensor_setup.h"
#include "sparsecap/eval/simulated_take.h"
#include "sparsecap/replay/session.h"
#include "sparsecap/sim/recording.h"
#include "sparsecap/tools/bvh.h"
#include "sparsecap/tools/bvh_pose.h"
#include "sparsecap/tools/clip_manifest.h"
#include "sparsecap/tools/synthetic_database.h"
#include "test_support.h"

using namespace sparsecap;

namespace {

struct SmallDatabase {
  tools::BlobBytes bytes;
  BlobView view;
};

SmallDatabase& database() {
  static SmallDatabase db = [] {
    const tools::ClipManifestResult m = tools::read_clip_manifest(test::mocap_dir() / "clips.tsv");
    REQUIRE(m.ok());
    const auto sources = bake::select_sources(m.manifest, {"cmu-daz/014/*"}, {"cmu-daz/014/14_37.bvh"});
    SmallDatabase out;
    bake::BakeOptions options;
    options.fit_global_model = true;  // for krr
    options.global_model.feature_count = 500;
    out.bytes = bake::bake_database(sources, options);
    REQUIRE(verify_blob(out.bytes, BlobVerifyLevel::kFull, &out.view) == Result::ok);
    return out;
  }();
  return db;
}

std::vector<Pose> test_clip_poses(const char* path, double rate_hz) {
  const tools::BvhReadResult read = tools::read_bvh_file(test::mocap_dir() / path);
  REQUIRE(read.ok());
  std::vector<Pose> poses(static_cast<std::size_t>(read.clip.frame_count));
  for (int f = 0; f < read.clip.frame_count; ++f) {
    REQUIRE(tools::bvh_frame_to_pose(read.clip, f, 0.01f, poses[static_cast<std::size_t>(f)]) == Result::ok);
  }
  return bake::resample(poses, 1.0 / read.clip.frame_time_s, rate_hz);
}

// The held-out clip 14_37 as perfect sensors of the small database.
eval::EvalTake held_out_take(const SmallDatabase& db, Skeleton* out_skeleton = nullptr) {
  Skeleton skeleton;
  SensorSet set;
  REQUIRE(db.view.load_skeleton(&skeleton) == Result::ok);
  REQUIRE(db.view.load_sensor_set(&set) == Result::ok);
  if (out_skeleton != nullptr) *out_skeleton = skeleton;
  const std::vector<Pose> poses = test_clip_poses("cmu-daz/014/14_37.bvh", 60.0);
  return eval::perfect_sensor_take(skeleton, set, poses, 60.0, "014/14_37", "B");
}

}  // namespace

TEST_CASE("every method reconstructs a held-out clip from perfect sensors") {
  SmallDatabase& db = database();
  std::vector<eval::EvalTake> takes{held_out_take(db)};
  eval::EvalRunOptions options;
  options.methods = {
      ReconstructionMethod::kIkOnly,           ReconstructionMethod::kNearest,   ReconstructionMethod::kBlend,
      ReconstructionMethod::kLocalLinear,      ReconstructionMethod::kKernelCca, ReconstructionMethod::kGlobalKernelCca,
      ReconstructionMethod::kGlobalKernelRidge};
  options.sensor_counts = {5, 3};
  const std::vector<eval::EvalRow> rows = eval::run_evaluation(db.view, takes, options);
  std::map<std::string, eval::Metrics> all;
  for (const eval::EvalRow& r : rows) {
    if (r.clip != "all") continue;
    MESSAGE(r.method << " " << r.sensors << ": MPJPE " << r.metrics.mpjpe_cm << " cm, rot " << r.metrics.rot_deg
                     << " deg, EE " << r.metrics.ee_cm << " cm, jitter " << r.metrics.jitter << " (gt "
                     << r.metrics.jitter_gt << "), p50 " << r.time_p50_us << " us");
    all[r.method + std::to_string(r.sensors)] = r.metrics;
  }
  REQUIRE(all.size() == 14);
  // IK pins the end effectors onto perfect sensors.
  CHECK(all["kcca5"].ee_cm < 0.5);
  CHECK(all["krr5"].ee_cm < 0.5);
  // The data-driven methods beat IK only on joint rotations.
  CHECK(all["kcca5"].rot_deg < all["ik5"].rot_deg - 2.0);
  CHECK(all["kcca5"].mpjpe_cm < 6.0);
  CHECK(all["krr5"].rot_deg < all["ik5"].rot_deg - 2.0);
  CHECK(all["krr5"].mpjpe_cm < 6.0);
  // Without the ankle sensors krr takes the local KCCA path on the live sensors (with krr's own
  // limb swivel, so close to kcca's figures but not equal).
  CHECK(all["krr3"].mpjpe_cm < 1.1 * all["kcca3"].mpjpe_cm);
}

TEST_CASE("krr needs a blob with the global pose model") {
  tools::SyntheticDatabaseOptions o;
  o.pose_count = 300;
  o.clip_length = 100;
  const tools::BlobBytes bytes = tools::build_blob(tools::make_synthetic_database(o));
  BlobView view;
  REQUIRE(verify_blob(bytes, BlobVerifyLevel::kFull, &view) == Result::ok);
  REQUIRE_FALSE(view.has_global_model());
  ReconstructorConfig config;
  config.method = ReconstructionMethod::kGlobalKernelRidge;
  Reconstructor reconstructor;
  CHECK(reconstructor.init(view, config) == Result::not_found);
  config.method = ReconstructionMethod::kKernelCca;
  CHECK(reconstructor.init(view, config) == Result::ok);
}

TEST_CASE("replaying the recording eval writes gives eval's own input and poses") {
  SmallDatabase& db = database();
  const sim::SimulationSource source =
      sim::load_simulation_source(test::mocap_dir() / "cmu-daz/088/88_10.bvh", 0.01f, 60.0, true);
  for (const bool arms_down : {false, true}) {
    CAPTURE(arms_down);
    sim::SimulationOptions options;
    options.seed = 5;
    options.arms_down_hold_s = arms_down ? 1.0 : 0.0;
    sim::Recording recording;
    const eval::EvalTake take = eval::simulated_take(db.view, source, 60.0, options, "88_10", "t", &recording);
    // Through the CSV text, as `sparsecap-tool eval --sensors-out` and `sparsecap replay` do.
    std::string csv;
    REQUIRE_FALSE(sim::write_recording(recording, csv).has_value());
    const sim::RecordingReadResult read = sim::read_recording(csv);
    REQUIRE(read.ok());
    SensorSet set;
    REQUIRE(db.view.load_sensor_set(&set) == Result::ok);
    std::string why;
    const auto session = replay::calibrate_session(db.view, sim::to_tracker_frames(read.recording, set), &why);
    REQUIRE_MESSAGE(session.has_value(), why);
    CHECK(session->quality.arm_pivots == (arms_down ? 2 : 0));
    REQUIRE(session->frames.size() == take.frames.size());
    Reconstructor a, b;
    REQUIRE(a.init(db.view, {}) == Result::ok);
    REQUIRE(b.init(db.view, {}) == Result::ok);
    ReconstructedFrame fa, fb;
    float worst = 0.0f;
    for (std::size_t f = 0; f < take.frames.size(); ++f) {
      REQUIRE(a.step(take.frames[f], &fa) == Result::ok);
      REQUIRE(b.step(session->frames[f], &fb) == Result::ok);
      for (int j = 0; j < fa.pose.joint_count; ++j) {
        // Bit-identical coefficients, not an angle: the angle of equal quaternions can come out
        // at 1e-16 rad where the compiler fuses multiply-adds (GCC on aarch64).
        const auto i = static_cast<std::size_t>(j);
        if (fa.pose.local_rotations[i].coeffs() != fb.pose.local_rotations[i].coeffs()) {
          worst =
              std::max(worst, std::max(rotation_angle_between(fa.pose.local_rotations[i], fb.pose.local_rotations[i]),
                                       std::numeric_limits<float>::min()));
        }
      }
      worst = std::max(worst, (fa.pose.local_translations[0] - fb.pose.local_translations[0]).norm());
    }
    CHECK(worst == 0.0f);
  }
}

TEST_CASE("confidence: the nearest-pose distance is reported, and far from the database the pose is IK only's") {
  SmallDatabase& db = database();
  Skeleton skeleton;
  const eval::EvalTake take = held_out_take(db, &skeleton);
  ReconstructorConfig near_config;
  near_config.method = ReconstructionMethod::kGlobalKernelRidge;
  ReconstructorConfig far_config = near_config;
  far_config.far_start = 0.0f;
  far_config.far_end = 1e-9f;  // every frame counts as far
  ReconstructorConfig ik_config;
  ik_config.method = ReconstructionMethod::kIkOnly;
  Reconstructor near, far, ik;
  REQUIRE(near.init(db.view, near_config) == Result::ok);
  REQUIRE(far.init(db.view, far_config) == Result::ok);
  REQUIRE(ik.init(db.view, ik_config) == Result::ok);
  const JointIndex abdomen = skeleton.find("abdomen");
  REQUIRE(abdomen >= 0);
  ReconstructedFrame a, b, c;
  float far_vs_ik = 0.0f, near_vs_ik = 0.0f, far_vs_ik_any_joint = 0.0f;
  int finite_distances = 0;
  const std::size_t frames = std::min<std::size_t>(300, take.frames.size());
  REQUIRE(frames > 100);
  for (std::size_t f = 0; f < frames; ++f) {
    REQUIRE(near.step(take.frames[f], &a) == Result::ok);
    REQUIRE(far.step(take.frames[f], &b) == Result::ok);
    REQUIRE(ik.step(take.frames[f], &c) == Result::ok);
    if (std::isfinite(a.nearest_distance_sq) && a.nearest_distance_sq >= 0.0f) ++finite_distances;
    const auto j = static_cast<std::size_t>(abdomen);
    far_vs_ik = std::max(far_vs_ik, rotation_angle_between(b.pose.local_rotations[j], c.pose.local_rotations[j]));
    near_vs_ik = std::max(near_vs_ik, rotation_angle_between(a.pose.local_rotations[j], c.pose.local_rotations[j]));
    for (int joint = 0; joint < skeleton.joint_count(); ++joint) {
      const auto i = static_cast<std::size_t>(joint);
      far_vs_ik_any_joint =
          std::max(far_vs_ik_any_joint, rotation_angle_between(b.pose.local_rotations[i], c.pose.local_rotations[i]));
    }
  }
  CHECK(finite_distances == static_cast<int>(frames));
  // The temporal filter only smooths toward the same T-pose rotation: equal to IK only's.
  CHECK(far_vs_ik < 1e-3f);
  // The limbs too: the swivel goes to IK only's with the pose (krr's own weight is 0.5).
  CHECK(far_vs_ik_any_joint < 1e-3f);
  CHECK(near_vs_ik > 0.05f);  // the model moves the spine
}

TEST_CASE("the right hand alone: the body is placed from the hand, which IK pins to its sensor") {
  const tools::ClipManifestResult m = tools::read_clip_manifest(test::mocap_dir() / "clips.tsv");
  REQUIRE(m.ok());
  const auto sources =
      bake::select_sources(m.manifest, {"cmu-daz/014/14_1*", "cmu-daz/014/14_2*"}, {"cmu-daz/014/14_37.bvh"});
  bake::BakeOptions options;
  options.sensors = {"rhand"};
  const tools::BlobBytes bytes = bake::bake_database(sources, options);
  BlobView view;
  REQUIRE(verify_blob(bytes, BlobVerifyLevel::kFull, &view) == Result::ok);
  SensorSet set;
  REQUIRE(view.load_sensor_set(&set) == Result::ok);
  REQUIRE(set.count == 1);
  CHECK(set.sensors[0].name_view() == "rhand");
  CHECK(eval::sensor_setup(set, 1).mask == 1u);
  SensorSet five;
  REQUIRE(database().view.load_sensor_set(&five) == Result::ok);
  CHECK(eval::sensor_setup(five, 1).mask == 0u);  // the right hand of a pelvis-first set cannot stand alone

  Skeleton skeleton;
  REQUIRE(view.load_skeleton(&skeleton) == Result::ok);
  const std::vector<Pose> poses = test_clip_poses("cmu-daz/014/14_37.bvh", 60.0);
  std::vector<eval::EvalTake> takes{eval::perfect_sensor_take(skeleton, set, poses, 60.0, "014/14_37", "B")};
  eval::EvalRunOptions run;
  run.methods = {ReconstructionMethod::kIkOnly, ReconstructionMethod::kBlend, ReconstructionMethod::kKernelCca};
  run.sensor_counts = {1};
  std::map<std::string, eval::Metrics> all;
  for (const eval::EvalRow& r : eval::run_evaluation(view, takes, run)) {
    if (r.clip != "all") continue;
    MESSAGE(r.method << " 1: MPJPE " << r.metrics.mpjpe_cm << " cm, rot " << r.metrics.rot_deg << " deg, EE "
                     << r.metrics.ee_cm << " cm");
    all[r.method] = r.metrics;
  }
  REQUIRE(all.size() == 3);
  for (const auto& [method, metrics] : all) CHECK(metrics.ee_cm < 0.5);  // the hand meets its sensor
  // The database places the body far better than the T-pose hung from the hand.
  CHECK(all["kcca"].mpjpe_cm < 0.6 * all["ik"].mpjpe_cm);
  CHECK(all["blend"].mpjpe_cm < 0.6 * all["ik"].mpjpe_cm);
  CHECK(all["kcca"].rot_deg < all["ik"].rot_deg);

  // A set with a pelvis sensor must still put it first.
  options.sensors = {"rhand", "pelvis"};
  CHECK_THROWS_AS(bake::bake_database(sources, options), bake::BakeError);
}

TEST_CASE("the end-effector lag is the delay of the velocity tracks, blind to a constant offset") {
  eval::MetricJoints joints;
  joints.body = {0, 1, 2};
  joints.end_effectors = {1, 2};
  joints.root = 0;
  auto track = [](double t, int k) {
    return Vec3(static_cast<float>(0.3 * std::sin(0.11 * t + k)),
                static_cast<float>(0.2 * std::cos(0.07 * t * (k + 1))),
                static_cast<float>(0.1 * std::sin(0.05 * t + 2.0 * k)));
  };
  for (const double delay : {1.5, -0.74, 0.0}) {
    std::vector<eval::FrameJoints> truth(400), predicted(400);
    for (std::size_t f = 0; f < truth.size(); ++f) {
      for (auto* frames : {&truth, &predicted}) {
        (*frames)[f].world_positions.resize(3);
        (*frames)[f].local_rotations.assign(3, Quat::Identity());
      }
      for (int k = 0; k < 3; ++k) {
        truth[f].world_positions[static_cast<std::size_t>(k)] = track(static_cast<double>(f), k);
        // Late by `delay` frames, and 4 cm off: a calibration residual must not look like lag.
        predicted[f].world_positions[static_cast<std::size_t>(k)] =
            track(static_cast<double>(f) - delay, k) + Vec3(0.04f, -0.02f, 0.03f);
      }
    }
    eval::MetricAccumulator acc;
    acc.add_take(predicted, truth, joints, 60.0);
    const eval::Metrics m = acc.result();
    MESSAGE("delay " << delay << ": end-effector lag " << m.ee_lag_frames << ", body lag " << m.lag_frames);
    CHECK(std::abs(m.ee_lag_frames - delay) < 0.03);
  }
}
