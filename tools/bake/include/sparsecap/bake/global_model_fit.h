// Fits the blob's global pose model (blob::GlobalModelRecord, docs/blob-format.md): kernel ridge
// regression from the standardised lookup features to every body joint's local rotation, with
// the Gaussian kernel approximated by random Fourier features. Host side: allocates freely,
// reports bad input with std::invalid_argument.
//
//   outputs   per joint, the rotation vector of mean^-1 q (mean: the database's mean rotation)
//   kernel    exp(-|x - x'|^2 / (2 sigma^2)), sigma = bandwidth_factor x the median distance
//             between random pairs of training features
//   features  z_r(x) = sqrt(2 / R) cos(w_r . x + b_r), w_r ~ N(0, I / sigma^2), b_r ~ U(0, 2 pi)
//   ridge     (Zc^T Zc + lambda n I) A = Zc^T Yc on centred features and targets, intercept apart
//   choice    lambda from the candidates by the mean joint rotation error on held-out clips,
//             then refitted on every training sample (the held-out clips included)
// The normal equations are accumulated in blocks of samples, so memory is O(R^2) whatever the
// database size, and the time is O(n R^2) for n training samples (capped by max_training_samples).
#pragma once

#include <cstdint>
#include <functional>
#include <vector>

#include "sparsecap/tools/blob_builder.h"

namespace sparsecap::bake {

struct GlobalModelFitOptions {
  /// R, the random features, 1..blob::kMaxGlobalFeatures.
  int feature_count = 2000;
  /// sigma over the median pairwise feature distance.
  float bandwidth_factor = 1.5f;
  /// Regulariser candidates (lambda per sample), 1..blob::kMaxRidgeCandidates of them, > 0.
  std::vector<float> ridge_candidates{1e-5f, 1e-4f, 1e-3f, 1e-2f};
  /// Train on every n-th pose of each clip (consecutive frames are nearly duplicates)...
  int training_stride = 2;
  /// ...with the stride raised until at most this many samples remain.
  std::size_t max_training_samples = 200000;
  /// Clips whose index % validation_every == validation_every - 1 choose lambda; 0 or 1: no
  /// validation, the first candidate is taken.
  int validation_every = 6;
  /// Most validation samples kept (their random features are held in memory).
  std::size_t max_validation_samples = 20000;
  std::uint64_t seed = 1;
  /// Called with a stage name and the fraction of it done; may be empty.
  std::function<void(const char* stage, double fraction)> progress;
};

/// Fits the model on contents (features, rotations and clips as the builder takes them). The
/// output joints are the non-root joints whose rotation varies in the database. Throws
/// std::invalid_argument for bad options or a database without a varying joint.
tools::GlobalModelContents fit_global_model(const tools::BlobContents& contents, const GlobalModelFitOptions& options);

}  // namespace sparsecap::bake
