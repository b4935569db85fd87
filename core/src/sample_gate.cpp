#include "sparsecap/core/sample_gate.h"

#include <algorithm>
#include <cmath>

namespace sparsecap {

int SampleGate::apply(TrackerFrame* frame) {
  int rejected = 0;
  const int count = std::clamp(frame->sensor_count, 0, kMaxSensors);
  for (int i = 0; i < count; ++i) {
    const auto k = static_cast<std::size_t>(i);
    TrackerSample& s = frame->samples[k];
    if (!s.tracked) continue;
    const Vec3& p = s.position;
    const Quat& q = s.orientation;
    const bool finite = std::isfinite(p.x()) && std::isfinite(p.y()) && std::isfinite(p.z()) && std::isfinite(q.w()) &&
                        std::isfinite(q.x()) && std::isfinite(q.y()) && std::isfinite(q.z());
    // Each coordinate bounded first, so the norms below cannot overflow.
    bool plausible = finite && std::abs(p.x()) <= options_.max_range_m && std::abs(p.y()) <= options_.max_range_m &&
                     std::abs(p.z()) <= options_.max_range_m && std::abs(q.w()) <= 2.0f && std::abs(q.x()) <= 2.0f &&
                     std::abs(q.y()) <= 2.0f && std::abs(q.z()) <= 2.0f;
    plausible = plausible && p.norm() <= options_.max_range_m &&
                std::abs(q.norm() - 1.0f) <= options_.max_quaternion_norm_error;
    if (plausible && have_[k]) {
      const double dt = std::max(0.0, frame->time_s - last_time_s_[k]);
      const double reach =
          static_cast<double>(options_.max_speed_m_s) * dt + static_cast<double>(options_.jump_slack_m);
      plausible = static_cast<double>((p - last_[k].position).norm()) <= reach;
    }
    if (plausible) {
      last_[k] = s;
      last_time_s_[k] = frame->time_s;
      have_[k] = true;
      continue;
    }
    s.position = have_[k] ? last_[k].position : Vec3::Zero();
    s.orientation = have_[k] ? last_[k].orientation : Quat::Identity();
    s.tracked = false;
    ++rejected;
  }
  rejected_ += static_cast<std::uint64_t>(rejected);
  return rejected;
}

}  // namespace sparsecap
