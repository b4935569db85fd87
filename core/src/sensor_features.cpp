#include "sparsecap/core/sensor_features.h"

#include <cmath>

namespace sparsecap {

Transform world_from_heading(const SensorSample& pelvis, const Vec3& pelvis_forward_local) {
  const Vec3 forward = pelvis.orientation * pelvis_forward_local;
  const float horizontal = std::hypot(forward.x(), forward.z());
  const float yaw = horizontal > 1e-6f ? std::atan2(forward.x(), forward.z()) : 0.0f;
  Transform t;
  t.rotation = Quat(Eigen::AngleAxisf(yaw, Vec3::UnitY()));
  t.translation = Vec3(pelvis.position.x(), 0.0f, pelvis.position.z());
  return t;
}

Vec3 rotation_log(const Quat& q_in) {
  const Quat q = q_in.w() < 0.0f ? Quat(-q_in.w(), -q_in.x(), -q_in.y(), -q_in.z()) : q_in;
  const float s = q.vec().norm();
  if (s < 1e-7f) return 2.0f * q.vec();  // first order: angle ~ 2 s, axis along vec
  const float angle = 2.0f * std::atan2(s, q.w());
  return q.vec() * (angle / s);
}

Quat rotation_exp(const Vec3& v) {
  const float angle = v.norm();
  if (angle < 1e-7f) return Quat(1.0f, 0.5f * v.x(), 0.5f * v.y(), 0.5f * v.z()).normalized();
  const float half = 0.5f * angle;
  const Vec3 axis_sin = v * (std::sin(half) / angle);
  return Quat(std::cos(half), axis_sin.x(), axis_sin.y(), axis_sin.z());
}

bool SensorFeatureJob::validate() const {
  if (sensor_set == nullptr || sensor_set->count <= 0 || !(dt_s > 0.0f)) return false;
  const auto n = static_cast<std::size_t>(sensor_set->count);
  return now.size() >= n && previous.size() >= n && before_previous.size() >= n &&
         out_features.size() >= static_cast<std::size_t>(sensor_set->feature_dimension());
}

Result SensorFeatureJob::run() const {
  if (!validate()) return Result::invalid_argument;
  const Transform heading = world_from_heading(now[0], sensor_set->pelvis_forward_local);
  const Quat heading_from_world = heading.rotation.conjugate();
  const float inv_dt = 1.0f / dt_s;
  std::size_t out = 0;
  auto put = [&](const Vec3& v) {
    out_features[out++] = v.x();
    out_features[out++] = v.y();
    out_features[out++] = v.z();
  };
  for (int t = 0; t < kFeatureTermCount; ++t) {
    const auto term = static_cast<FeatureTerm>(t);
    if (!(sensor_set->weights[term] > 0.0f)) continue;
    for (int s = 0; s < sensor_set->count; ++s) {
      const auto i = static_cast<std::size_t>(s);
      const SensorSample& a = now[i];
      const SensorSample& b = previous[i];
      const SensorSample& c = before_previous[i];
      switch (term) {
        case FeatureTerm::kPosition: put(heading_from_world * (a.position - heading.translation)); break;
        case FeatureTerm::kOrientation: {
          const Mat3 r = (heading_from_world * a.orientation).toRotationMatrix();
          put(r.col(0));
          put(r.col(1));
          break;
        }
        case FeatureTerm::kVelocity: put(heading_from_world * ((a.position - b.position) * inv_dt)); break;
        case FeatureTerm::kAngularVelocity:
          put(heading_from_world * (rotation_log(a.orientation * b.orientation.conjugate()) * inv_dt));
          break;
        case FeatureTerm::kAcceleration:
          put(heading_from_world * ((a.position - 2.0f * b.position + c.position) * (inv_dt * inv_dt)));
          break;
        case FeatureTerm::kAngularAcceleration: {
          const Vec3 w_now = rotation_log(a.orientation * b.orientation.conjugate()) * inv_dt;
          const Vec3 w_before = rotation_log(b.orientation * c.orientation.conjugate()) * inv_dt;
          put(heading_from_world * ((w_now - w_before) * inv_dt));
          break;
        }
      }
    }
  }
  return Result::ok;
}

}  // namespace sparsecap
