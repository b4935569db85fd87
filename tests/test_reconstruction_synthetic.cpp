// The reconstruction pipeline end to end on the synthetic database (synthetic_mocap_support.h)
// with perfect sensors, so core keeps an accuracy test on a machine without ../shared: every
// method reconstructs the held-out synthetic clip with bounded error, IK pins the end
// effectors, and the data-driven methods beat IK only on the joints the sensors do not see.
#include <doctest/doctest.h>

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
