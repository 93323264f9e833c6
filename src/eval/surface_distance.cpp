#include "treerecon/eval/surface_distance.h"

#include <algorithm>
#include <cmath>

#include <tbb/parallel_for.h>

#include "treerecon/cloud/kd_tree.h"
#include "treerecon/core/random.h"

namespace treerecon {
namespace {

struct Triangle {
  Eigen::Vector3f a, b, c;
};

struct Samples {
  std::vector<Triangle> triangles;
  std::vector<Eigen::Vector3f> points;
  std::vector<std::uint32_t> triangle_of;
  std::vector<float> weight;  // area represented by each sample
  double area = 0.0;
  double spacing = 0.0;
};

// Closest point on triangle abc to p (Ericson, Real-Time Collision Detection, 5.1.5).
Eigen::Vector3f closest_on_triangle(const Eigen::Vector3f& p, const Triangle& t) {
  const Eigen::Vector3f ab = t.b - t.a, ac = t.c - t.a, ap = p - t.a;
  const float d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0 && d2 <= 0) return t.a;
  const Eigen::Vector3f bp = p - t.b;
  const float d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0 && d4 <= d3) return t.b;
  const float vc = d1 * d4 - d3 * d2;
  if (vc <= 0 && d1 >= 0 && d3 <= 0) return t.a + ab * (d1 / (d1 - d3));
  const Eigen::Vector3f cp = p - t.c;
  const float d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0 && d5 <= d6) return t.c;
  const float vb = d5 * d2 - d1 * d6;
  if (vb <= 0 && d2 >= 0 && d6 <= 0) return t.a + ac * (d2 / (d2 - d6));
  const float va = d3 * d6 - d5 * d4;
  if (va <= 0 && (d4 - d3) >= 0 && (d5 - d6) >= 0) return t.b + (t.c - t.b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
  const float denom = 1.0f / (va + vb + vc);
  return t.a + ab * (vb * denom) + ac * (vc * denom);
}

Samples sample_surface(const std::vector<Mesh>& meshes, const Eigen::Vector3d& origin,
                       const SurfaceDistanceOptions& o) {
  Samples s;
  for (const Mesh& m : meshes) {
    const Eigen::Vector3f shift = (m.origin - origin).cast<float>();
    for (std::size_t k = 0; k + 2 < m.indices.size(); k += 3) {
      const Triangle t{m.positions[m.indices[k]] + shift, m.positions[m.indices[k + 1]] + shift,
                       m.positions[m.indices[k + 2]] + shift};
      if (!t.a.allFinite() || !t.b.allFinite() || !t.c.allFinite()) continue;
      s.area += 0.5 * static_cast<double>((t.b - t.a).cross(t.c - t.a).norm());
      s.triangles.push_back(t);
    }
  }
  if (s.triangles.empty() || !(s.area > 0.0)) return s;
  double spacing = std::max(o.sample_spacing, 1e-6);
  if (s.area / (spacing * spacing) > static_cast<double>(o.max_samples))
    spacing = std::sqrt(s.area / static_cast<double>(o.max_samples));
  s.spacing = spacing;
  const double per_area = 1.0 / (spacing * spacing);
  Rng rng(o.seed);
  for (std::size_t i = 0; i < s.triangles.size(); ++i) {
    const Triangle& t = s.triangles[i];
    const double area = 0.5 * static_cast<double>((t.b - t.a).cross(t.c - t.a).norm());
    if (!(area > 0.0)) continue;
    // Every triangle gets at least one sample, so thin features are never missed.
    const auto n = std::max<std::size_t>(1, static_cast<std::size_t>(area * per_area + rng.uniform()));
    for (std::size_t k = 0; k < n; ++k) {
      double u = rng.uniform(), v = rng.uniform();
      if (u + v > 1.0) {
        u = 1.0 - u;
        v = 1.0 - v;
      }
      s.points.push_back(t.a + (t.b - t.a) * static_cast<float>(u) + (t.c - t.a) * static_cast<float>(v));
      s.triangle_of.push_back(static_cast<std::uint32_t>(i));
      s.weight.push_back(static_cast<float>(area / static_cast<double>(n)));
    }
  }
  return s;
}

// Weighted quantile of values (weights may be all equal).
double quantile(std::vector<std::pair<float, float>> vw, double q) {
  if (vw.empty()) return 0.0;
  std::sort(vw.begin(), vw.end());
  double total = 0.0;
  for (const auto& p : vw) total += p.second;
  double acc = 0.0;
  for (const auto& p : vw) {
    acc += p.second;
    if (acc >= q * total) return p.first;
  }
  return vw.back().first;
}

std::vector<float> point_distances(const Samples& s, const PointCloud& cloud) {
  std::vector<float> out(cloud.size(), 0.0f);
  if (s.points.empty()) return out;
  const KdTree tree(s.points);
  // 16 nearest samples: with 8, 1 cm off a 1 cm x 5 cm facet grid the closest facet was missed
  // (max error 0.6 mm); with 16 the test's error is below 0.1 mm.
  constexpr std::size_t k = 16;
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, cloud.size(), 4096), [&](const auto& range) {
    std::uint32_t idx[k];
    float d2[k];
    for (std::size_t i = range.begin(); i != range.end(); ++i) {
      const Eigen::Vector3f& p = cloud.positions()[i];
      const std::size_t n = tree.knn(p, k, idx, d2);
      float best = INFINITY;
      for (std::size_t j = 0; j < n; ++j)
        best = std::min(best, (closest_on_triangle(p, s.triangles[s.triangle_of[idx[j]]]) - p).squaredNorm());
      out[i] = std::sqrt(best);
    }
  });
  return out;
}

}  // namespace

std::vector<float> point_to_surface_distances(const std::vector<Mesh>& meshes, const PointCloud& cloud,
                                              const SurfaceDistanceOptions& options) {
  return point_distances(sample_surface(meshes, cloud.origin(), options), cloud);
}

SurfaceDistances surface_distances(const std::vector<Mesh>& meshes, const PointCloud& cloud,
                                   const SurfaceDistanceOptions& options) {
  SurfaceDistances r;
  r.points = cloud.size();
  const Samples s = sample_surface(meshes, cloud.origin(), options);
  r.samples = s.points.size();
  r.surface_area = s.area;
  r.spacing = s.spacing;
  if (s.points.empty() || cloud.empty()) return r;

  const std::vector<float> pd = point_distances(s, cloud);
  std::vector<std::pair<float, float>> pv(pd.size());
  double sum = 0.0;
  for (std::size_t i = 0; i < pd.size(); ++i) {
    pv[i] = {pd[i], 1.0f};
    sum += pd[i];
    r.points_max = std::max(r.points_max, static_cast<double>(pd[i]));
  }
  r.points_mean = sum / static_cast<double>(pd.size());
  r.points_median = quantile(pv, 0.5);
  r.points_p95 = quantile(std::move(pv), 0.95);

  const KdTree cloud_tree(cloud.positions());
  std::vector<float> sd(s.points.size());
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, s.points.size(), 4096), [&](const auto& range) {
    for (std::size_t i = range.begin(); i != range.end(); ++i) sd[i] = std::sqrt(cloud_tree.nearest(s.points[i]).second);
  });
  std::vector<std::pair<float, float>> sv(sd.size());
  double wsum = 0.0, dsum = 0.0, far = 0.0;
  for (std::size_t i = 0; i < sd.size(); ++i) {
    sv[i] = {sd[i], s.weight[i]};
    wsum += s.weight[i];
    dsum += static_cast<double>(s.weight[i]) * sd[i];
    if (sd[i] > options.far_threshold) far += s.weight[i];
    r.surface_max = std::max(r.surface_max, static_cast<double>(sd[i]));
  }
  r.surface_mean = dsum / wsum;
  r.surface_far_share = far / wsum;
  r.surface_median = quantile(sv, 0.5);
  r.surface_p95 = quantile(std::move(sv), 0.95);
  return r;
}

}  // namespace treerecon
