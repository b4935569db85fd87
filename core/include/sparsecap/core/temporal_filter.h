// Temporal filter of the reconstructed poses (paper 5.3, eq. 6), applied before the limb IK.
//
// The paper writes, after Lee 2008's notation,
//     y = y_t (x) ((y_{t-1} (x) (y_{t-2} (x) y_{t-1})^beta) (x) y_t)^alpha,
// with alpha = 0.3, beta = 0.4, where p (x) q between two orientations is the displacement from p
// to q, p^-1 q, a displacement applied to an orientation is the product, and q^s is the scaled
// rotation exp(s log q). Read as "continue the motion of the last two frames a little, then pull
// the current frame toward that", per joint:
//
//     prediction  p = y_{t-1} * (y_{t-2}^-1 * y_{t-1})^beta
//     output      y = y_t * (y_t^-1 * p)^alpha
//
// i.e. p goes on from y_{t-1} by the fraction beta of the last frame-to-frame displacement, and
// y moves from y_t the fraction alpha of the way toward p (alpha = 0: y = y_t; alpha = 1: y = p).
// Displacements are right (body-frame) quotients and every log takes the shorter way round, so
// the sign of any input quaternion does not matter. The literal symbol order of the outer term,
// (prediction (x) y_t)^alpha = (p^-1 y_t)^alpha, would push y_t away from p instead of toward it;
// the reading above is the one that makes the filter a smoother.
//
// The root translation is filtered with the linear analogue:
//     p = x_{t-1} + beta (x_{t-1} - x_{t-2}),   x = x_t + alpha (p - x_t).
//
// y_{t-1} and y_{t-2} are, by default, the filter's own previous OUTPUTS: the paper calls them
// "the reproduced poses in the previous two frames", i.e. what was shown (a caller whose limb IK
// changes the shown pose after the filter can record that pose with replace_last_output()).
// That makes the filter
// recursive, y_t' = (1 - a) y_t + a (1 + b) y'_{t-1} - a b y'_{t-2} in the linear case (poles of
// modulus sqrt(a b) = 0.35 for the paper's weights: stable, decays within a few frames). The
// option FilterHistory::kRawInput uses the previous unfiltered inputs instead (a three-tap FIR:
// less lag, less smoothing).
//
// Lag on a constant velocity v per frame, steady state, in the linear case:
//   filtered history: a (1 - b) / (1 - a) v  (0.257 frames for 0.3, 0.4; 0.429 without the
//                     prediction, b = 0);
//   raw history:      a (1 - b) v            (0.18 frames; 0.3 with b = 0).
#pragma once

#include <array>
#include <cstdint>

#include "sparsecap/core/pose.h"
#include "sparsecap/core/result.h"

namespace sparsecap {

/// Which previous frames feed the prediction.
enum class FilterHistory : std::uint8_t {
  kFilteredOutput = 0,  ///< the filter's previous outputs, as the paper (default)
  kRawInput = 1,        ///< the previous inputs, unfiltered
};

struct TemporalFilterOptions {
  /// Pull toward the prediction, in [0, 1]; 0 passes the input through.
  float alpha = 0.3f;
  /// Share of the last frame-to-frame displacement the prediction continues, in [0, 1].
  float beta = 0.4f;
  FilterHistory history = FilterHistory::kFilteredOutput;
  /// Filter the root joint's translation (joint 0).
  bool filter_root_translation = true;
  /// Filter the other joints' translations too (off: they pass through; they are usually the
  /// constant rest offsets).
  bool filter_joint_translations = false;
};

/// True when alpha and beta are finite and in [0, 1] and history is a known value.
bool is_valid(const TemporalFilterOptions& options);

/// The filter of eq. 6 over whole poses, with the two previous frames as fixed-capacity state
/// (no heap). Rules for the first frames: the first two frames after construction or reset()
/// pass through unchanged (there is no y_{t-2} yet); from the third on, every joint is filtered.
class TemporalFilter {
 public:
  TemporalFilter() = default;
  explicit TemporalFilter(const TemporalFilterOptions& options) : options_(options) {}

  /// Replaces the options, keeping the history; invalid_argument (nothing changed) when
  /// is_valid(options) is false.
  Result set_options(const TemporalFilterOptions& options);
  const TemporalFilterOptions& options() const { return options_; }

  /// Forgets the history: the next two frames pass through.
  void reset();

  /// Frames in the history, 0, 1 or 2.
  int history_size() const { return history_size_; }
  /// True when the last run() filtered (false for the pass-through frames).
  bool last_filtered() const { return last_filtered_; }

  /// True when the options are valid, out is set, in.joint_count lies in [0, kMaxJoints] and,
  /// with a non-empty history, equals the history's joint count.
  bool validate(const Pose& in, const Pose* out) const;
  /// Filters one frame into *out (which may be &in) and records the frame in the history.
  /// invalid_argument, with nothing changed, when validate() is false (a skeleton change needs
  /// reset() first).
  Result run(const Pose& in, Pose* out);

  /// Replaces the newest history frame (the last output) by the pose actually shown, for a
  /// pipeline that changes the output after the filter (limb IK) and wants y_{t-1}, y_{t-2} to
  /// be the displayed poses. invalid_argument, nothing changed, under FilterHistory::kRawInput,
  /// with an empty history or a different joint count.
  Result replace_last_output(const Pose& shown);

 private:
  TemporalFilterOptions options_{};
  // history_[newest_] is frame t-1, history_[1 - newest_] frame t-2.
  std::array<Pose, 2> history_{};
  int newest_ = 0;
  int history_size_ = 0;
  bool last_filtered_ = false;
};

}  // namespace sparsecap
