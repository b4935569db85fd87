// The frame loop allocates nothing after Reconstructor::init(), on the synthetic database
// (synthetic_mocap_support.h), so core keeps this proof on a machine without ../shared.
#include <doctest/doctest.h>

#include "frame_loop_alloc_check.h"
#include "synthetic_mocap_support.h"

using namespace sparsecap;

TEST_CASE("synthetic database: 10,000 frames of every method allocate nothing after init") {
  test::check_frame_loop_allocates_nothing(test::synthetic_mocap().view, test::synthetic_held_out_take());
}
