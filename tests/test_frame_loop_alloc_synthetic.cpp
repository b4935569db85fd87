// The frame loop allocates nothing after Reconstructor::init(), on the synthetic database
// (synthetic_mocap_support.h), so core keeps this proof on a machine without ../shared.
#include <doctest/doctest.h>

#include "frame_loop_alloc_check.h"
#include "synthetic_mocap_support.h"

using namespace sparsecap;

TEST_CASE("synthetic database: 10,000 frames of every method allocate nothing after init") {
  const test::SyntheticMocap& db = test::synthetic_mocap();
  Skeleton skeleton;
  SensorSet set;
  REQUIRE(db.view.load_skeleton(&skeleton) == Result::ok);
  REQUIRE(db.view.load_sensor_set(&set) == Result::ok);
  REQUIRE(set.count == 5);
  test::check_frame_loop_allocates_nothing(db.view, eval::perfect_sensor_take(skeleton, set, db.held_out, 60.0, "synth_9", "t"));
}
