// Motion capture the project makes itself, for the suites that must run on a machine without
// ../shared: a small database baked from the synthesizer's clips (sim::write_humanoid_clip,
// seeds 1-4, 20 s each, through the real bake) and a held-out clip of another seed.
#pragma once

#include <doctest/doctest.h>

#include <filesystem>
#include <string>
#include <vector>

#include <unistd.h>

#include "sparsecap/bake/bake.h"
#include "sparsecap/core/blob.h"
#include "sparsecap/eval/eval_take.h"
#include "sparsecap/sim/humanoid.h"
#include "sparsecap/tools/bvh.h"
#include "sparsecap/tools/bvh_pose.h"

namespace sparsecap::test {

struct SyntheticMocap {
  tools::BlobBytes bytes;
  BlobView view;
  Skeleton skeleton;  ///< the database's (the humanoid's)
  SensorSet set;      ///< the database's five sensors
  /// The held-out clip (seed 9, 20 s), read back from its BVH file: poses of the database
  /// skeleton in metres at 60 Hz.
  std::vector<Pose> held_out;
};

/// Baked once per suite (with the global pose model, for krr); the clips are written to a
/// temporary folder and removed.
inline const SyntheticMocap& synthetic_mocap() {
  static const SyntheticMocap db = [] {
    const std::filesystem::path dir =
        std::filesystem::temp_directory_path() / ("sparsecap-synthetic-mocap-" + std::to_string(::getpid()));
    std::filesystem::create_directories(dir);
    std::vector<bake::BakeSource> sources;
    for (std::uint64_t seed = 1; seed <= 4; ++seed) {
      const std::filesystem::path file = dir / ("synth_" + std::to_string(seed) + ".bvh");
      REQUIRE_NOTHROW(sim::write_humanoid_clip(file, {20.0, 60.0, seed}));
      sources.push_back({"synthetic/" + file.filename().string(), file, 60.0, true, 0.01f, {}});
    }
    const std::filesystem::path held_out = dir / "synth_9.bvh";
    REQUIRE_NOTHROW(sim::write_humanoid_clip(held_out, {20.0, 60.0, 9}));
    SyntheticMocap out;
    bake::BakeOptions options;
    options.fit_global_model = true;
    options.global_model.feature_count = 256;
    out.bytes = bake::bake_database(sources, options);
    const tools::BvhReadResult read = tools::read_bvh_file(held_out);
    REQUIRE(read.ok());
    out.held_out.resize(static_cast<std::size_t>(read.clip.frame_count));
    for (int f = 0; f < read.clip.frame_count; ++f) {
      REQUIRE(tools::bvh_frame_to_pose(read.clip, f, 0.01f, out.held_out[static_cast<std::size_t>(f)]) == Result::ok);
    }
    std::filesystem::remove_all(dir);
    REQUIRE(verify_blob(out.bytes, BlobVerifyLevel::kFull, &out.view) == Result::ok);
    REQUIRE(out.view.load_skeleton(&out.skeleton) == Result::ok);
    REQUIRE(out.view.load_sensor_set(&out.set) == Result::ok);
    REQUIRE(out.set.count == 5);
    return out;  // moved or elided: the view's buffer stays where it is
  }();
  return db;
}

/// The held-out clip as perfect sensors of the synthetic database (eval::perfect_sensor_take).
inline eval::EvalTake synthetic_held_out_take() {
  const SyntheticMocap& db = synthetic_mocap();
  return eval::perfect_sensor_take(db.skeleton, db.set, db.held_out, 60.0, "synthetic/synth_9.bvh", "S");
}

}  // namespace sparsecap::test
