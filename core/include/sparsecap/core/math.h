// Math types of the runtime: Eigen fixed-size float vectors and Hamilton quaternions.
//
// Conventions (docs/conventions.md): right-handed, Y up, metres, radians inside core.
// Quaternions are Hamilton, written and stored (w, x, y, z) in files and blobs; Eigen's
// Quaternionf constructor takes (w, x, y, z) too. A transform named T_A_B maps coordinates
// expressed in frame B into frame A: p_A = T_A_B * p_B, and T_A_C = T_A_B * T_B_C.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

namespace sparsecap {

using Vec3 = Eigen::Vector3f;
using Mat3 = Eigen::Matrix3f;
using Quat = Eigen::Quaternionf;

/// A rigid transform: rotate, then translate. p' = rotation * p + translation.
struct Transform {
  Quat rotation = Quat::Identity();
  Vec3 translation = Vec3::Zero();

  static Transform identity() { return {}; }

  /// Applies the transform to a point.
  Vec3 operator*(const Vec3& point) const { return rotation * point + translation; }
  /// Composition: (a * b) * p == a * (b * p).
  Transform operator*(const Transform& rhs) const {
    return {rotation * rhs.rotation, rotation * rhs.translation + translation};
  }
  /// The inverse transform: inverse() * (*this) is the identity.
  Transform inverse() const {
    const Quat inv = rotation.conjugate();
    return {inv, -(inv * translation)};
  }
};

/// Axis order of a three-angle rotation, named by the order the angles are listed in BVH
/// CHANNELS. kZXY means R = Rz(a0) * Rx(a1) * Ry(a2): the listed-first axis is outermost.
enum class EulerOrder : std::uint8_t { kXYZ, kXZY, kYXZ, kYZX, kZXY, kZYX };

/// All six orders, for iteration.
inline constexpr EulerOrder kAllEulerOrders[] = {EulerOrder::kXYZ, EulerOrder::kXZY, EulerOrder::kYXZ,
                                                 EulerOrder::kYZX, EulerOrder::kZXY, EulerOrder::kZYX};

/// Axis index (0 = X, 1 = Y, 2 = Z) of the i-th listed angle of an order, i in [0, 3).
int euler_axis(EulerOrder order, int i);

/// Three-letter name such as "ZXY".
const char* euler_order_name(EulerOrder order);

/// The rotation R = R_a0(angles[0]) * R_a1(angles[1]) * R_a2(angles[2]), angles in radians,
/// listed in the order's axis order.
Quat quat_from_euler(EulerOrder order, const Vec3& angles_rad);

/// Angles (radians, listed in the order's axis order) whose quat_from_euler is q. The middle
/// angle lies in [-pi/2, pi/2], the others in [-pi, pi]; at gimbal lock the last angle is 0.
Vec3 euler_from_quat(EulerOrder order, const Quat& q);

/// q or -q, whichever lies in the hemisphere of reference (dot product >= 0). Both are the
/// same rotation; averaging and regression need one sign.
inline Quat same_hemisphere(const Quat& q, const Quat& reference) {
  return q.dot(reference) < 0.0f ? Quat(-q.w(), -q.x(), -q.y(), -q.z()) : q;
}

/// Geodesic angle in radians between two rotations, in [0, pi]; independent of quaternion sign.
float rotation_angle_between(const Quat& a, const Quat& b);

inline constexpr float kPi = 3.14159265358979323846f;
constexpr float degrees_to_radians(float degrees) { return degrees * (kPi / 180.0f); }
constexpr float radians_to_degrees(float radians) { return radians * (180.0f / kPi); }

}  // namespace sparsecap
