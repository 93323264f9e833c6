#include "treerecon/skeleton/synthetic_tree.h"

#include <cmath>
#include <numbers>

#include "treerecon/core/random.h"
#include "treerecon/skeleton/compare.h"

namespace treerecon {

namespace {

// Two unit vectors orthogonal to d (and to each other).
void basis(const Eigen::Vector3d& d, Eigen::Vector3d& u, Eigen::Vector3d& v) {
  const Eigen::Vector3d helper = std::abs(d.z()) < 0.9 ? Eigen::Vector3d::UnitZ() : Eigen::Vector3d::UnitX();
  u = d.cross(helper).normalized();
  v = d.cross(u).normalized();
}

}  // namespace

SyntheticAxisTree make_synthetic_axis_tree(const SyntheticAxisTreeOptions& o) {
  constexpr double pi = std::numbers::pi;
  std::vector<AxisSegment> cyl;  // relative to the trunk base
  const double h = o.trunk_height;
  // Trunk in two pieces with a little taper.
  cyl.push_back({{0, 0, 0}, {0, 0, 0.6 * h}, o.trunk_radius});
  cyl.push_back({{0, 0, 0.6 * h}, {0, 0, h}, 0.8 * o.trunk_radius});
  const int nf = o.first_order;
  for (int i = 0; i < nf; ++i) {
    const double f = nf > 1 ? static_cast<double>(i) / (nf - 1) : 0.0;
    const double z = h * (0.35 + 0.55 * f);
    const double azimuth = i * 137.5 * pi / 180.0;
    const double elevation = (25.0 + 30.0 * f) * pi / 180.0;
    const Eigen::Vector3d d(std::cos(elevation) * std::cos(azimuth), std::cos(elevation) * std::sin(azimuth),
                            std::sin(elevation));
    const double len = 1.4 - 0.6 * f;
    const double r = 0.08 - 0.05 * f;
    const Eigen::Vector3d a(0, 0, z);
    cyl.push_back({a, a + len * d, r});
    Eigen::Vector3d u, v;
    basis(d, u, v);
    for (int j = 0; j < o.second_order; ++j) {
      const double t = 0.45 + 0.3 * j;
      const double side = (j % 2 == 0) ? 1.0 : -1.0;
      const double angle = 40.0 * pi / 180.0;
      // Alternate sides, tilted upward so they do not hang into the parent's neighbours.
      const Eigen::Vector3d lateral = (side * u + 0.6 * Eigen::Vector3d::UnitZ()).normalized();
      const Eigen::Vector3d dj = (std::cos(angle) * d + std::sin(angle) * (lateral - lateral.dot(d) * d).normalized()).normalized();
      const Eigen::Vector3d aj = a + t * len * d;
      cyl.push_back({aj, aj + 0.4 * len * dj, 0.02 - 0.01 * (j % 2) * f});
    }
  }

  std::vector<double> cumulative;
  double area = 0;
  for (const auto& c : cyl) {
    area += 2 * pi * c.radius * (c.b - c.a).norm();
    cumulative.push_back(area);
  }
  // Inside another (flat-ended) cylinder: the projection lies within its length and the radial
  // distance is below its radius. A capsule test (distance to the segment) would also drop the
  // surface near joints inside the hemispherical caps, leaving unsampled rings there.
  auto inside_other = [&](const Eigen::Vector3d& p, std::size_t self) {
    for (std::size_t k = 0; k < cyl.size(); ++k) {
      if (k == self) continue;
      const Eigen::Vector3d ab = cyl[k].b - cyl[k].a;
      const double len2 = ab.squaredNorm();
      const double t = len2 > 0 ? (p - cyl[k].a).dot(ab) / len2 : 0.0;
      if (t < 0 || t > 1) continue;
      if ((p - (cyl[k].a + t * ab)).squaredNorm() < cyl[k].radius * cyl[k].radius) return true;
    }
    return false;
  };

  Rng rng(o.seed);
  SyntheticAxisTree out;
  out.cloud.set_origin(o.origin);
  out.cloud.reserve(o.points);
  while (out.cloud.size() < o.points) {
    const double pick = rng.uniform() * area;
    std::size_t k = 0;
    while (k + 1 < cyl.size() && cumulative[k] < pick) ++k;
    const auto& c = cyl[k];
    const Eigen::Vector3d d = (c.b - c.a).normalized();
    Eigen::Vector3d u, v;
    basis(d, u, v);
    const double t = rng.uniform() * (c.b - c.a).norm();
    const double phi = rng.uniform() * 2 * pi;
    const Eigen::Vector3d p = c.a + t * d + c.radius * (std::cos(phi) * u + std::sin(phi) * v);
    if (inside_other(p, k)) continue;
    const Eigen::Vector3d noise(rng.normal(0, o.noise), rng.normal(0, o.noise), rng.normal(0, o.noise));
    out.cloud.add_world(o.origin + p + noise);
  }
  for (const auto& c : cyl) out.axes.push_back({o.origin + c.a, o.origin + c.b, c.radius});
  return out;
}

}  // namespace treerecon
