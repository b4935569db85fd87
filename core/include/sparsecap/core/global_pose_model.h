// The blob's global pose model at run time (blob::GlobalModelRecord, docs/blob-format.md): one
// standardised feature vector in, the local rotations of the model's output joints out. The
// cost is R x (D + 3J) multiply-adds and R cosines, whatever the database's size; nothing is
// allocated (the scratch is fixed-size).
#pragma once

#include <array>
#include <span>

#include "sparsecap/core/blob.h"
#include "sparsecap/core/pose.h"
#include "sparsecap/core/result.h"

namespace sparsecap {

/// Working memory of one evaluation (about 35 KB): allocate it once.
struct GlobalPoseModelScratch {
  alignas(64) std::array<float, blob::kMaxGlobalFeatures> features{};
  alignas(64) std::array<float, 3 * kMaxJoints> outputs{};
};

/// Evaluates `model` on a standardised feature vector of the blob it belongs to and writes the
/// rotations of its output joints into *pose (other joints untouched).
struct GlobalPoseModelJob {
  const GlobalModelView* model = nullptr;
  /// feature_stride floats: the feature_dimension standardised features, then zeros.
  std::span<const float> standardised;
  GlobalPoseModelScratch* scratch = nullptr;
  Pose* pose = nullptr;

  /// invalid_argument for a missing model, scratch or pose, a feature span shorter than the
  /// model's stride, or a pose with fewer joints than the model's largest output joint.
  Result run() const;
};

}  // namespace sparsecap
