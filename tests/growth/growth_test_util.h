#pragma once
// A stand-in bounding volume for growth tests and benchmarks: an ellipsoidal crown on a
// cylindrical trunk zone, root at the origin, Y up. The SDF is a Lipschitz-1 bound (exact sign).
#include <algorithm>
#include <cmath>

#include "treerecon/growth/growth.h"

namespace treerecon::test {

inline GrowthVolume ellipsoid_volume(double height = 10.0, double crown_base = 2.5, double rx = 4.0, double rz = 4.0,
                                     double trunk_radius = 0.25) {
  GrowthVolume v;
  const double ry = (height - crown_base) / 2, cy = crown_base + ry;
  const double rmin = std::min({rx, ry, rz});
  v.distance = [=](const Eigen::Vector3d& p) {
    const Eigen::Vector3d q(p.x() / rx, (p.y() - cy) / ry, p.z() / rz);
    const double crown = (q.norm() - 1.0) * rmin;  // |grad| <= 1
    const double trunk = std::max(std::hypot(p.x(), p.z()) - 2.5 * trunk_radius, std::max(-p.y() - 0.05, p.y() - cy));
    return std::min(crown, trunk);
  };
  v.bounds = Aabb3d(Eigen::Vector3d(-rx, -0.05, -rz), Eigen::Vector3d(rx, height, rz));
  v.height = height;
  v.trunk_radius = trunk_radius;
  return v;
}

}  // namespace treerecon::test
