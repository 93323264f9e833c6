#include "debug_optimize.h"  // first: see there
#include "treerecon/cloud/synthetic.h"

#include <cmath>
#include <numbers>

#include "treerecon/core/random.h"

namespace treerecon {

namespace {
// Two unit vectors perpendicular to `a` and to each other.
void basis(const Eigen::Vector3d& a, Eigen::Vector3d& u, Eigen::Vector3d& v) {
  u = (std::abs(a.z()) < 0.9 ? a.cross(Eigen::Vector3d::UnitZ()) : a.cross(Eigen::Vector3d::UnitX())).normalized();
  v = a.cross(u);
}
}  // namespace

std::vector<Cylinder> synthetic_tree_cylinders(const SyntheticTreeOptions& o) {
  Rng rng(o.seed);
  std::vector<Cylinder> cyl;
  cyl.push_back({Eigen::Vector3d::Zero(), Eigen::Vector3d::UnitZ(), o.trunk_height, o.trunk_radius});
  for (int b = 0; b < o.branches; ++b) {
    // Spiral phyllotaxis (golden angle) up the upper two thirds of the trunk.
    const double h = o.trunk_height * (0.35 + 0.6 * (b + 0.5) / std::max(1, o.branches));
    const double az = b * 2.399963229728653 + rng.uniform(-0.2, 0.2);
    const double elev = rng.uniform(0.35, 0.9);  // radians above horizontal
    const Eigen::Vector3d axis(std::cos(az) * std::cos(elev), std::sin(az) * std::cos(elev), std::sin(elev));
    const double radius = o.trunk_radius * rng.uniform(0.2, 0.4);
    const double length = o.trunk_height * rng.uniform(0.3, 0.5) * (1.2 - 0.5 * (b + 0.5) / std::max(1, o.branches));
    cyl.push_back({Eigen::Vector3d(0, 0, h), axis, length, radius});
  }
  return cyl;
}

PointCloud synthetic_tree(const SyntheticTreeOptions& o) {
  const auto cyl = synthetic_tree_cylinders(o);
  Rng rng(o.sample_seed != 0 ? o.sample_seed : o.seed ^ 0x5eedULL);
  double area = 0;
  for (const auto& c : cyl) area += 2 * std::numbers::pi * c.radius * c.length;
  const auto leaf_points = static_cast<std::size_t>(o.leaf_fraction * static_cast<double>(o.points));
  const std::size_t wood_points = o.points - leaf_points;
  PointCloud cloud;
  cloud.reserve(o.points);
  auto& pts = cloud.positions();
  for (std::size_t i = 0; i < wood_points; ++i) {
    // Pick a cylinder with probability proportional to its area.
    double r = rng.uniform() * area;
    std::size_t c = 0;
    for (; c + 1 < cyl.size(); ++c) {
      r -= 2 * std::numbers::pi * cyl[c].radius * cyl[c].length;
      if (r < 0) break;
    }
    const Cylinder& cy = cyl[c];
    Eigen::Vector3d u, v;
    basis(cy.axis, u, v);
    const double t = rng.uniform() * cy.length;
    const double a = rng.uniform() * 2 * std::numbers::pi;
    Eigen::Vector3d p = cy.base + t * cy.axis + cy.radius * (std::cos(a) * u + std::sin(a) * v);
    pts.push_back(p.cast<float>());
  }
  for (std::size_t i = 0; i < leaf_points; ++i) {
    const Cylinder& cy = cyl[1 + rng.below(cyl.size() - 1)];
    const Eigen::Vector3d tip = cy.base + cy.length * cy.axis;
    const double s = 0.15 * o.trunk_height / 4.0;
    pts.push_back((tip + Eigen::Vector3d(rng.normal(0, s), rng.normal(0, s), rng.normal(0, s))).cast<float>());
  }
  if (o.noise > 0) {
    for (auto& p : pts) p += Eigen::Vector3d(rng.normal(0, o.noise), rng.normal(0, o.noise), rng.normal(0, o.noise)).cast<float>();
  }
  return cloud;
}

std::vector<Eigen::Vector3f> synthetic_ground(double radius, double slope_deg, double spacing, double hole_radius,
                                              double noise, std::uint64_t seed) {
  Rng rng(seed);
  const double tan_s = std::tan(slope_deg * std::numbers::pi / 180.0);
  std::vector<Eigen::Vector3f> out;
  const auto steps = static_cast<long>(std::ceil(radius / spacing));
  for (long i = -steps; i <= steps; ++i) {
    for (long j = -steps; j <= steps; ++j) {
      const double x = (static_cast<double>(i) + rng.uniform(-0.4, 0.4)) * spacing;
      const double y = (static_cast<double>(j) + rng.uniform(-0.4, 0.4)) * spacing;
      const double rr = std::hypot(x, y);
      if (rr > radius || rr < hole_radius) continue;
      const double z = y * tan_s + (noise > 0 ? rng.normal(0, noise) : 0.0);
      out.emplace_back(static_cast<float>(x), static_cast<float>(y), static_cast<float>(z));
    }
  }
  return out;
}

}  // namespace treerecon
