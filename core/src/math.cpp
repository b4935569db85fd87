#include "sparsecap/core/math.h"

#include <algorithm>
#include <cmath>

namespace sparsecap {
namespace {

constexpr int kAxes[6][3] = {{0, 1, 2}, {0, 2, 1}, {1, 0, 2}, {1, 2, 0}, {2, 0, 1}, {2, 1, 0}};
constexpr const char* kNames[6] = {"XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX"};

Vec3 unit_axis(int axis) { return Vec3::Unit(axis); }

}  // namespace

int euler_axis(EulerOrder order, int i) { return kAxes[static_cast<int>(order)][i]; }

const char* euler_order_name(EulerOrder order) { return kNames[static_cast<int>(order)]; }

Quat quat_from_euler(EulerOrder order, const Vec3& angles_rad) {
  const int* axes = kAxes[static_cast<int>(order)];
  const Quat q = Quat(Eigen::AngleAxisf(angles_rad[0], unit_axis(axes[0]))) *
                 Quat(Eigen::AngleAxisf(angles_rad[1], unit_axis(axes[1]))) *
                 Quat(Eigen::AngleAxisf(angles_rad[2], unit_axis(axes[2])));
  return q.normalized();
}

Vec3 euler_from_quat(EulerOrder order, const Quat& q) {
  // R = R_i(a) R_j(b) R_k(c). With s = +1 for cyclic (i, j, k) and -1 otherwise:
  //   sin b = s R[i][k],  a = atan2(-s R[j][k], R[k][k]),  c = atan2(-s R[i][j], R[i][i]).
  // Computed in double: float loses the middle angle near +-90 degrees.
  const int* axes = kAxes[static_cast<int>(order)];
  const int i = axes[0], j = axes[1], k = axes[2];
  const double s = ((j - i + 3) % 3 == 1) ? 1.0 : -1.0;
  const Eigen::Matrix3d r = q.cast<double>().normalized().toRotationMatrix();
  const double sin_b = std::clamp(s * r(i, k), -1.0, 1.0);
  const double b = std::asin(sin_b);
  double a = 0.0, c = 0.0;
  if (std::abs(sin_b) < 1.0 - 1e-9) {
    a = std::atan2(-s * r(j, k), r(k, k));
    c = std::atan2(-s * r(i, j), r(i, i));
  } else {
    // Gimbal lock: only a + c (or a - c) is defined. Take c = 0 and read a from
    // R_i(a) = R * R_j(b)^T, a rotation about axis i.
    const Eigen::Matrix3d m = r * Eigen::AngleAxisd(b, Eigen::Vector3d::Unit(j)).toRotationMatrix().transpose();
    const int i1 = (i + 1) % 3, i2 = (i + 2) % 3;
    a = std::atan2(m(i2, i1), m(i1, i1));
  }
  return Vec3(static_cast<float>(a), static_cast<float>(b), static_cast<float>(c));
}

float rotation_angle_between(const Quat& a, const Quat& b) {
  // 2 atan2(|v|, |w|) of the relative rotation: accurate for small angles, where acos of the
  // dot product loses half the digits.
  const Eigen::Quaterniond d = a.cast<double>().normalized().conjugate() * b.cast<double>().normalized();
  return static_cast<float>(2.0 * std::atan2(d.vec().norm(), std::abs(d.w())));
}

}  // namespace sparsecap
