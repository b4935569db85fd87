// The whole frame loop (features, kNN, local model, pose, filter, IK) allocates nothing after
// Reconstructor::init(), on a database of real clips (the synthetic variant:
// test_frame_loop_alloc_synthetic.cpp).
#include <doctest/doctest.h>

#include "frame_loop_alloc_check.h"
#include "sparsecap/bake/bake.h"
#include "sparsecap/bake/motion_ops.h"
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
  const tools::BlobBytes bytes =
      bake::bake_database(bake::select_sources(m.manifest, {"cmu-daz/088/88_0*"}, {}), bake_options);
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
  test::check_frame_loop_allocates_nothing(view, eval::perfect_sensor_take(skeleton, set, poses, 60.0, "88_10", "t"));
}
