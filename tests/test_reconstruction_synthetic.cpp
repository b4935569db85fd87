// The reconstruction pipeline end to end on the synthetic database (synthetic_mocap_support.h)
// with perfect sensors, so core keeps an accuracy test on a machine without ../shared: every
// method reconstructs the held-out synthetic clip with bounded error, IK pins the end
// effectors, and the data-driven methods beat IK only on the joints the sensors do not see.
#include <doctest/doctest.h>

#include <limits>
#include <map>
#include <string>

#include "sparsecap/eval/evaluate.h"
#include "synthetic_mocap_support.h"

using namespace sparsecap;

TEST_CASE("synthetic database: every method reconstructs the held-out synthetic clip with bounded error") {
  const eval::EvalTake take = test::synthetic_held_out_take();
  eval::EvalRunOptions options;
  options.methods = {ReconstructionMethod::kIkOnly, ReconstructionMethod::kNearest, ReconstructionMethod::kKernelCca,
                     ReconstructionMethod::kGlobalKernelRidge};
  options.sensor_counts = {5};
  const std::vector<eval::EvalRow> rows = eval::run_evaluation(test::synthetic_mocap().view, {take}, options);
  std::map<std::string, eval::Metrics> all;
  for (const eval::EvalRow& row : rows) {
    if (row.clip == "all") all[row.method] = row.metrics;
  }
  REQUIRE(all.size() == 4);
  for (const auto& [method, m] : all) {
    MESSAGE(method << ": MPJPE " << m.mpjpe_cm << " cm, end effectors " << m.ee_cm << " cm, rotations " << m.rot_deg
                   << " deg");
  }
  // Perfect sensors and limb IK: the end effectors sit on their sensors.
  CHECK(all["kcca"].ee_cm < 0.5);
  CHECK(all["krr"].ee_cm < 0.5);
  CHECK(all["ik"].ee_cm < 0.5);
  // The motion is like the database's (same body, other seed): the data-driven methods place
  // every joint within a few centimetres, and better than IK alone on the rotations.
  CHECK(all["kcca"].mpjpe_cm < 3.0);
  CHECK(all["krr"].mpjpe_cm < 1.0);
  CHECK(all["nn"].mpjpe_cm < 6.0);
  CHECK(all["kcca"].rot_deg < all["ik"].rot_deg);
  CHECK(all["krr"].rot_deg < all["ik"].rot_deg);
}

TEST_CASE(
    "torso lean: a performer leaning further than the database is followed from the hands; IK only is unchanged") {
  const test::SyntheticMocap& db = test::synthetic_mocap();
  const JointIndex abdomen = db.skeleton.find("abdomen");
  REQUIRE(abdomen > 0);
  // The held-out clip with the torso bent 20 degrees further forward at the abdomen than it is.
  std::vector<Pose> leaning = db.held_out;
  const Quat lean(Eigen::AngleAxisf(20.0f * 3.14159265f / 180.0f, Vec3::UnitX()));
  for (Pose& pose : leaning) {
    Quat& q = pose.local_rotations[static_cast<std::size_t>(abdomen)];
    q = (lean * q).normalized();
  }
  const eval::EvalTake take = eval::perfect_sensor_take(db.skeleton, db.set, leaning, 60.0, "synthetic/leaning", "S");
  const auto run = [&](bool lean_on) {
    eval::EvalRunOptions options;
    options.methods = {ReconstructionMethod::kIkOnly, ReconstructionMethod::kNearest,
                       ReconstructionMethod::kGlobalKernelRidge};
    options.sensor_counts = {5};
    if (!lean_on) options.base.torso_align_prior = options.base.torso_reach_prior = -1.0f;
    std::map<std::string, eval::Metrics> all;
    for (const eval::EvalRow& row : eval::run_evaluation(db.view, {take}, options)) {
      if (row.clip == "all") all[row.method] = row.metrics;
    }
    REQUIRE(all.size() == 3);
    return all;
  };
  auto on = run(true), off = run(false);
  MESSAGE("MPJPE without the lean / with it: nn " << off["nn"].mpjpe_cm << " / " << on["nn"].mpjpe_cm << " cm, krr "
                                                  << off["krr"].mpjpe_cm << " / " << on["krr"].mpjpe_cm << " cm; ik "
                                                  << on["ik"].mpjpe_cm);
  CHECK(on["nn"].mpjpe_cm < off["nn"].mpjpe_cm - 0.3);  // measured 4.22 -> 3.66
  CHECK(on["krr"].mpjpe_cm <= off["krr"].mpjpe_cm);
  CHECK(on["ik"].mpjpe_cm == off["ik"].mpjpe_cm);
  CHECK(on["ik"].rot_deg == off["ik"].rot_deg);
}

TEST_CASE("torso lean: the config rejects a prior or a turn limit that is not a number") {
  ReconstructorConfig config;
  CHECK(config.validate());
  config.torso_align_prior = std::numeric_limits<float>::quiet_NaN();
  CHECK_FALSE(config.validate());
  config = {};
  config.torso_reach_prior = std::numeric_limits<float>::infinity();
  CHECK_FALSE(config.validate());
  config = {};
  config.torso_max_turn_deg = -1.0f;
  CHECK_FALSE(config.validate());
}
