#include "sparsecap/core/temporal_filter.h"

#include <cmath>

#include "sparsecap/core/sensor_features.h"  // rotation_log, rotation_exp

namespace sparsecap {

namespace {

bool in_unit_interval(float x) { return std::isfinite(x) && x >= 0.0f && x <= 1.0f; }

// One joint's rotation, eq. 6 as read in temporal_filter.h:
//   p = y1 * (y2^-1 * y1)^beta,   y = y0 * (y0^-1 * p)^alpha,
// q^s = rotation_exp(s * rotation_log(q)); rotation_log takes the shorter way round, so the
// signs of y0, y1, y2 do not matter. The result is put in y0's hemisphere.
Quat filter_rotation(const Quat& y0, const Quat& y1, const Quat& y2, float alpha, float beta) {
  const Quat prediction = y1 * rotation_exp(beta * rotation_log(y2.conjugate() * y1));
  const Quat y = y0 * rotation_exp(alpha * rotation_log(y0.conjugate() * prediction));
  return same_hemisphere(y.normalized(), y0);
}

// The linear analogue for translations.
Vec3 filter_translation(const Vec3& x0, const Vec3& x1, const Vec3& x2, float alpha, float beta) {
  const Vec3 prediction = x1 + beta * (x1 - x2);
  return x0 + alpha * (prediction - x0);
}

// Copies the first n joints of a pose (not the whole fixed-capacity arrays).
void copy_joints(const Pose& from, int n, Pose* to) {
  to->joint_count = n;
  for (int j = 0; j < n; ++j) {
    const auto i = static_cast<std::size_t>(j);
    to->local_rotations[i] = from.local_rotations[i];
    to->local_translations[i] = from.local_translations[i];
  }
}

}  // namespace

bool is_valid(const TemporalFilterOptions& options) {
  return in_unit_interval(options.alpha) && in_unit_interval(options.beta) &&
         (options.history == FilterHistory::kFilteredOutput || options.history == FilterHistory::kRawInput);
}

Result TemporalFilter::set_options(const TemporalFilterOptions& options) {
  if (!is_valid(options)) return Result::invalid_argument;
  options_ = options;
  return Result::ok;
}

void TemporalFilter::reset() {
  history_size_ = 0;
  newest_ = 0;
  last_filtered_ = false;
}

bool TemporalFilter::validate(const Pose& in, const Pose* out) const {
  if (!is_valid(options_) || out == nullptr) return false;
  if (in.joint_count < 0 || in.joint_count > kMaxJoints) return false;
  return history_size_ == 0 || history_[static_cast<std::size_t>(newest_)].joint_count == in.joint_count;
}

Result TemporalFilter::run(const Pose& in, Pose* out) {
  if (!validate(in, out)) return Result::invalid_argument;
  const int n = in.joint_count;
  // The slot of t-2 receives frame t; when in is the raw history it must be saved before *out
  // (possibly the same pose) is overwritten.
  const int oldest = 1 - newest_;
  Pose& slot = history_[static_cast<std::size_t>(oldest)];

  if (history_size_ < 2) {
    // First frames: pass through; the input is both the raw and the filtered frame.
    if (out != &in) copy_joints(in, n, out);
    copy_joints(in, n, &slot);
    newest_ = oldest;
    ++history_size_;
    last_filtered_ = false;
    return Result::ok;
  }

  const Pose& y1 = history_[static_cast<std::size_t>(newest_)];  // frame t-1
  const Pose& y2 = slot;                                         // frame t-2, overwritten below
  const float alpha = options_.alpha, beta = options_.beta;
  const bool keep_raw = options_.history == FilterHistory::kRawInput;
  out->joint_count = n;
  for (int j = 0; j < n; ++j) {
    const auto i = static_cast<std::size_t>(j);
    // Read everything of joint j before writing it: out may alias in, and slot aliases y2.
    const Quat q0 = in.local_rotations[i];
    const Vec3 x0 = in.local_translations[i];
    const Quat q = filter_rotation(q0, y1.local_rotations[i], y2.local_rotations[i], alpha, beta);
    const bool translate = j == 0 ? options_.filter_root_translation : options_.filter_joint_translations;
    const Vec3 x =
        translate ? filter_translation(x0, y1.local_translations[i], y2.local_translations[i], alpha, beta) : x0;
    out->local_rotations[i] = q;
    out->local_translations[i] = x;
    slot.local_rotations[i] = keep_raw ? q0 : q;
    slot.local_translations[i] = keep_raw ? x0 : x;
  }
  slot.joint_count = n;
  newest_ = oldest;
  last_filtered_ = true;
  return Result::ok;
}

Result TemporalFilter::replace_last_output(const Pose& shown) {
  if (options_.history != FilterHistory::kFilteredOutput || history_size_ == 0) return Result::invalid_argument;
  Pose& last = history_[static_cast<std::size_t>(newest_)];
  if (shown.joint_count != last.joint_count) return Result::invalid_argument;
  copy_joints(shown, shown.joint_count, &last);
  return Result::ok;
}

}  // namespace sparsecap
