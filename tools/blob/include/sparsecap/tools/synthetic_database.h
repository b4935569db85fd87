// A synthetic motion database for tests and benchmarks of the blob and its kd-tree search.
//
// It mimics the structure of real sensor features: each clip is an "activity", a smooth random
// motion (damped oscillators driven by noise) around its own centre in a low-dimensional latent
// space whose variance decays per dimension like a real PCA spectrum; the latent state is
// embedded in the D-dimensional feature space by a fixed random linear map plus a mild quadratic
// term, plus small isotropic noise. Two feature dimensions are constant zero, as the pelvis
// sensor's horizontal position is in the heading frame. The isotropic mode replaces all that by
// i.i.d. Gaussian features, the kd-tree's worst case.
//
// Only +, -, *, / and sqrt are used (no libm transcendentals, no std distributions), so the
// same options give the same bytes on every IEEE-754 machine: the golden blob relies on it.
#pragma once

#include <cstdint>
#include <vector>

#include "sparsecap/tools/blob_builder.h"

namespace sparsecap::tools {

struct SyntheticDatabaseOptions {
  std::uint32_t pose_count = 20000;
  /// Sensors of the set (pelvis first); with the default metric weights D = 12 per sensor.
  int sensor_count = 5;
  /// Dimension of the latent motion.
  int latent_dimension = 12;
  /// Latent dimension i has standard deviation spectrum_decay^i.
  double spectrum_decay = 0.85;
  /// Standard deviation of the isotropic noise, relative to the feature spread.
  double noise = 0.02;
  /// Worst case: i.i.d. standard normal features, no structure.
  bool isotropic = false;
  /// Poses per clip (the last clip takes the remainder).
  std::uint32_t clip_length = 1200;
  /// Skeleton size and how many of its joints move (the rest keep a constant rotation).
  int joint_count = 43;
  int animated_joint_count = 20;
  bool calibration_pose = true;
  std::uint64_t seed = 1;
};

/// The database, features standardised and weighted (and their normalisation recorded).
BlobContents make_synthetic_database(const SyntheticDatabaseOptions& options);

/// count query vectors (count x D, standardised with the database's normalisation) from new
/// motion of the same model: held-out clips the database does not contain.
std::vector<float> make_synthetic_queries(const SyntheticDatabaseOptions& options, const BlobContents& database,
                                          std::uint32_t count, std::uint64_t seed);

}  // namespace sparsecap::tools
