// Two helpers that the plant's Chapter 3 model and the controllers share.
#pragma once

#include <Eigen/Dense>

namespace ffsr {

/// [x]x: the cross-product matrix, skew(x) * y = x.cross(y).
inline Eigen::Matrix3d skew(const Eigen::Vector3d& x) {
  Eigen::Matrix3d S;
  S << 0, -x.z(), x.y(), x.z(), 0, -x.x(), -x.y(), x.x(), 0;
  return S;
}

/// -1, 0 or +1.
inline double sgn(double x) { return x > 0 ? 1.0 : (x < 0 ? -1.0 : 0.0); }

}  // namespace ffsr
