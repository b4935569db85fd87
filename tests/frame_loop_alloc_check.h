// The frame loop of every method allocates nothing after Reconstructor::init(), on view and a
// perfect-sensor take of it (every heap allocation of the process is counted,
// counting_allocator.h); shared by the suite on real clips and the synthetic one.
#pragma once

#include <doctest/doctest.h>

#include <string>

#include "counting_allocator.h"
#include "sparsecap/core/blob.h"
#include "sparsecap/core/reconstructor.h"
#include "sparsecap/eval/eval_take.h"

namespace sparsecap::test {

inline void check_frame_loop_allocates_nothing(const BlobView& view, eval::EvalTake take) {
  // Drop a hand now and then, so bridging and the masked search run too.
  for (std::size_t f = 0; f < take.frames.size(); ++f) {
    if (f % 97 < 30) take.frames[f].tracked &= ~(1u << 2);
  }
  for (ReconstructionMethod method :
       {ReconstructionMethod::kIkOnly, ReconstructionMethod::kBlend, ReconstructionMethod::kLocalLinear,
        ReconstructionMethod::kKernelCca, ReconstructionMethod::kGlobalKernelCca,
        ReconstructionMethod::kGlobalKernelRidge}) {
    CAPTURE(method_name(method));
    ReconstructorConfig config;
    config.method = method;
    // The paper's pipeline and the product's (krr with the input filter).
    config.input_filter =
        method == ReconstructionMethod::kKernelCca || method == ReconstructionMethod::kGlobalKernelRidge;
    Reconstructor reconstructor;
    REQUIRE(reconstructor.init(view, config) == Result::ok);
    const int frames =
        method == ReconstructionMethod::kKernelCca || method == ReconstructionMethod::kGlobalKernelRidge ? 10000 : 1000;
    ReconstructedFrame out;
    int failures = 0;
    start_counting_allocations();
    double t = 0.0;
    for (int i = 0; i < frames; ++i) {
      SensorFrame frame = take.frames[static_cast<std::size_t>(i) % take.frames.size()];
      frame.time_s = t;
      t += 1.0 / 60.0;
      if (reconstructor.step(frame, &out) != Result::ok) ++failures;
    }
    const long allocations = stop_counting_allocations();
    CHECK(failures == 0);
    CHECK(allocations == 0);
  }
  // The counter itself works: an allocation while counting is seen.
  start_counting_allocations();
  {
    Eigen::MatrixXf dynamic(16, 16);
    dynamic.setZero();
    CHECK(dynamic.sum() == 0.0f);
  }
  CHECK(stop_counting_allocations() > 0);
  MESSAGE("heap allocations counted through " << std::string(allocation_counting_method()));
}

}  // namespace sparsecap::test
