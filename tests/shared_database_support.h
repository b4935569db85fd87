// Shared by the calibration suites that need ../shared/mocap (test_calibration,
// test_hold_detection): a small database baked from shared clips and the recorded performer.
#pragma once

#include <doctest/doctest.h>

#include <string>
#include <vector>

#include "sparsecap/bake/bake.h"
#include "sparsecap/core/blob.h"
#include "sparsecap/core/pose.h"
#include "sparsecap/core/sensor_set.h"
#include "sparsecap/core/skeleton.h"
#include "sparsecap/sim/sensor_simulator.h"
#include "sparsecap/tools/clip_manifest.h"
#include "test_support.h"

namespace sparsecap::test {

/// A database baked from shared clips, verified, with what the calibration suites load from it.
struct SharedDatabase {
  tools::BlobBytes bytes;
  BlobView view;
  Skeleton skeleton;
  SensorSet set;
  Pose tpose;
};

/// Bakes the shared clips matching `globs` (clips.tsv paths) with the default options; REQUIREs
/// that the bake verifies and holds a skeleton, a sensor set and a calibration pose.
inline SharedDatabase bake_shared_database(const std::vector<std::string>& globs) {
  const tools::ClipManifestResult m = tools::read_clip_manifest(mocap_dir() / "clips.tsv");
  REQUIRE(m.ok());
  SharedDatabase db;
  db.bytes = bake::bake_database(bake::select_sources(m.manifest, globs, {}), {});
  REQUIRE(verify_blob(db.bytes, BlobVerifyLevel::kFull, &db.view) == Result::ok);
  REQUIRE(db.view.load_skeleton(&db.skeleton) == Result::ok);
  REQUIRE(db.view.load_sensor_set(&db.set) == Result::ok);
  REQUIRE(db.view.load_calibration_pose(&db.tpose) == Result::ok);
  return db;
}

/// The recorded performer of the calibration suites: subject 135's martial_04, loaded once.
inline const sim::SimulationSource& shared_performer() {
  static const sim::SimulationSource source =
      sim::load_simulation_source(mocap_dir() / "cmu-daz/135/martial_04.bvh", 0.01f, 120.0, true);
  return source;
}

}  // namespace sparsecap::test
