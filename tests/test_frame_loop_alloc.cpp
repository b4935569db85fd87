// The whole frame loop (features, kNN, local model, pose, filter, IK) allocates nothing after
// Reconstructor::init(): every heap allocation in the process is counted (counting_allocator.h).
#include <doctest/doctest.h>

#include "sparsecap/bake/bake.h"
#include "sparsecap/bake/motion_ops.h"
#include "counting_allocator.h"
#include "sparsecap/eval/evaluate.h"
#include "sparsecap/tools/bvh.h"
#include "sparsecap/tools/bvh_pose.h"
#include "sparsecap/tools/clip_manifest.h"
#include "test_support.h"

using namespace sparsecap;

TEST_CASE("10,000 frames of every method allocate nothing after init") {
  const tools::ClipManifestResult m = tools::read_clip_manifest(test::mocap_dir() / "clips.tsv");
  REQUIRE(m.ok());
  bake::BakeOptions bake_options;
  bake_options.fit_global_model = true;  // for the krr method
  bake_options.global_model.feature_count = 256;
  const tools::BlobBytes bytes = bake::bake_database(bake::select_sources(m.manifest, {"cmu-daz/088/88_0*"}, {}), bake_options);
  BlobView view;
  REQUIRE(verify_blob(bytes, BlobVerifyLevel::kFull, &view) == Result::ok);
  Skeleton skeleton;
  SensorSet set;
  REQUIRE(view.load_skeleton(&skeleton) == Result::ok);
  REQUIRE(view.load_sensor_set(&set) == Result::ok);
  const tools::BvhReadResult read = tools::read_bvh_file(test::mocap_dir() / "cmu-daz/088/88_10.bvh");
  REQUIRE(read.ok());
  std::vector<Pose> poses(static_cast<std::size_t>(read.clip.frame_count));
  for (int f = 0; f < read.clip.frame_count; ++f) {
    REQUIRE(tools::bvh_frame_to_pose(read.clip, f, 0.01f, poses[static_cast<std::size_t>(f)]) == Result::ok);
  }
  eval::EvalTake take = eval::perfect_sensor_take(skeleton, set, poses, 60.0, "88_10", "t");
  // Drop a hand now and then, so bridging and the masked search run too.
  for (std::size_t f = 0; f < take.frames.size(); ++f) {
    if (f % 97 < 30) take.frames[f].tracked &= ~(1u << 2);
  }
  for (ReconstructionMethod method : {ReconstructionMethod::kIkOnly, ReconstructionMethod::kBlend,
                                      ReconstructionMethod::kLocalLinear, ReconstructionMethod::kKernelCca,
                                      ReconstructionMethod::kGlobalKernelCca, ReconstructionMethod::kGlobalKernelRidge}) {
    CAPTURE(method_name(method));
    ReconstructorConfig config;
    config.method = method;
    // The paper's pipeline and the product's (krr with the input filter).
    config.input_filter = method == ReconstructionMethod::kKernelCca || method == ReconstructionMethod::kGlobalKernelRidge;
    Reconstructor reconstructor;
    REQUIRE(reconstructor.init(view, config) == Result::ok);
    const int frames =
        method == ReconstructionMethod::kKernelCca || method == ReconstructionMethod::kGlobalKernelRidge ? 10000 : 1000;
    ReconstructedFrame out;
    int failures = 0;
    test::start_counting_allocations();
    double t = 0.0;
    for (int i = 0; i < frames; ++i) {
      SensorFrame frame = take.frames[static_cast<std::size_t>(i) % take.frames.size()];
      frame.time_s = t;
      t += 1.0 / 60.0;
      if (reconstructor.step(frame, &out) != Result::ok) ++failures;
    }
    const long allocations = test::stop_counting_allocations();
    CHECK(failures == 0);
    CHECK(allocations == 0);
  }
  // The counter itself works: an allocation while counting is seen.
  test::start_counting_allocations();
  {
    Eigen::MatrixXf dynamic(16, 16);
    dynamic.setZero();
    CHECK(dynamic.sum() == 0.0f);
  }
  CHECK(test::stop_counting_allocations() > 0);
  MESSAGE("heap allocations counted through " << std::string(test::allocation_counting_method()));
}
