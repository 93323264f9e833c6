#include "treerecon/eval/surface_distance.h"

#include <algorithm>
#include <cmath>
#include <tuple>

#include <tbb/parallel_for.h>
#include <tbb/parallel_invoke.h>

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

void add_samples(Samples& s, const SurfaceDistanceOptions& o);

// The triangles in the cloud's frame, and (with `sample`) area samples on them.
Samples sample_surface(const std::vector<Mesh>& meshes, const Eigen::Vector3d& origin,
                       const SurfaceDistanceOptions& o, bool sample = true) {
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
  if (sample) add_samples(s, o);
  return s;
}

// Area samples on s.triangles (stochastically rounded per triangle, equal weights; seeded).
void add_samples(Samples& s, const SurfaceDistanceOptions& o) {
  if (s.triangles.empty() || !(s.area > 0.0)) return;
  double spacing = std::max(o.sample_spacing, 1e-6);
  if (s.area / (spacing * spacing) > static_cast<double>(o.max_samples))
    spacing = std::sqrt(s.area / static_cast<double>(o.max_samples));
  s.spacing = spacing;
  const double per_area = 1.0 / (spacing * spacing);
  const auto weight = static_cast<float>(1.0 / per_area);
  Rng rng(o.seed);
  for (std::size_t i = 0; i < s.triangles.size(); ++i) {
    const Triangle& t = s.triangles[i];
    const double area = 0.5 * static_cast<double>((t.b - t.a).cross(t.c - t.a).norm());
    if (!(area > 0.0)) continue;
    // Stochastic rounding of area x density: the expected count is proportional to the area,
    // so equal sample weights are unbiased. (A minimum of one sample per triangle cost more
    // samples than the area needs on tube meshes, whose tips have many tiny triangles.)
    const auto n = static_cast<std::size_t>(area * per_area + rng.uniform());
    for (std::size_t k = 0; k < n; ++k) {
      double u = rng.uniform(), v = rng.uniform();
      if (u + v > 1.0) {
        u = 1.0 - u;
        v = 1.0 - v;
      }
      s.points.push_back(t.a + (t.b - t.a) * static_cast<float>(u) + (t.c - t.a) * static_cast<float>(v));
      s.weight.push_back(weight);
    }
  }
  if (s.points.empty()) {
    // A surface smaller than one sample's share of area: its centroids stand for it.
    for (const Triangle& t : s.triangles) {
      s.points.push_back((t.a + t.b + t.c) / 3.0f);
      s.weight.push_back(0.5f * (t.b - t.a).cross(t.c - t.a).norm());
    }
  }
}

// Weighted median and 95th percentile of values (one sort for both).
std::pair<double, double> median_and_p95(std::vector<std::pair<float, float>> vw) {
  if (vw.empty()) return {0.0, 0.0};
  std::sort(vw.begin(), vw.end());
  double total = 0.0;
  for (const auto& p : vw) total += p.second;
  double acc = 0.0, median = vw.back().first;
  bool have_median = false;
  for (const auto& p : vw) {
    acc += p.second;
    if (!have_median && acc >= 0.5 * total) {
      median = p.first;
      have_median = true;
    }
    if (acc >= 0.95 * total) return {median, p.first};
  }
  return {median, vw.back().first};
}

// A bounding volume hierarchy over the triangles, for exact point -> surface distances (the
// closest point on the closest triangle; no sampling error).
class TriangleBvh {
 public:
  explicit TriangleBvh(const std::vector<Triangle>& triangles) : triangles_(triangles) {
    order_.resize(triangles.size());
    for (std::size_t i = 0; i < order_.size(); ++i) order_[i] = static_cast<std::uint32_t>(i);
    centroid_.resize(triangles.size());
    for (std::size_t i = 0; i < triangles.size(); ++i)
      centroid_[i] = (triangles[i].a + triangles[i].b + triangles[i].c) / 3.0f;
    nodes_.reserve(2 * triangles.size() / kLeafSize + 2);
    if (triangles.empty()) return;
    nodes_.emplace_back();
    build(0, 0, static_cast<std::uint32_t>(triangles.size()));
  }

  // Squared distance from p to the nearest triangle (INFINITY when there is none).
  float nearest_squared(const Eigen::Vector3f& p) const {
    float best = INFINITY;
    if (nodes_.empty()) return best;
    // At most one pending sibling per level plus two: 64 covers any median-split depth.
    std::uint32_t stack[64];
    int top = 0;
    stack[top++] = 0;
    while (top > 0) {
      const Node& n = nodes_[stack[--top]];
      if (n.box.squaredExteriorDistance(p) >= best) continue;
      if (n.count > 0) {
        for (std::uint32_t k = n.first; k < n.first + n.count; ++k)
          best = std::min(best, (closest_on_triangle(p, triangles_[order_[k]]) - p).squaredNorm());
        continue;
      }
      // Nearer child last on the stack, so it is visited first and tightens `best` early.
      const std::uint32_t l = n.first, r = n.first + 1;
      const float dl = nodes_[l].box.squaredExteriorDistance(p), dr = nodes_[r].box.squaredExteriorDistance(p);
      if (dl < dr) {
        stack[top++] = r;
        stack[top++] = l;
      } else {
        stack[top++] = l;
        stack[top++] = r;
      }
    }
    return best;
  }

 private:
  static constexpr std::uint32_t kLeafSize = 4;
  struct Node {
    Aabb3f box;
    std::uint32_t first = 0;  // leaf: first index into order_; inner: left child (right = +1)
    std::uint32_t count = 0;  // leaf: triangle count; inner: 0
  };

  // Fills node `index` for order_[begin, end); children are allocated in pairs.
  void build(std::uint32_t index, std::uint32_t begin, std::uint32_t end) {
    Aabb3f box, centres;
    for (std::uint32_t k = begin; k < end; ++k) {
      const Triangle& t = triangles_[order_[k]];
      box.extend(t.a);
      box.extend(t.b);
      box.extend(t.c);
      centres.extend(centroid_[order_[k]]);
    }
    nodes_[index].box = box;
    if (end - begin <= kLeafSize) {
      nodes_[index].first = begin;
      nodes_[index].count = end - begin;
      return;
    }
    // Median split on the longest side of the centroids' box: depth ~log2(n / leaf).
    int axis = 0;
    centres.sizes().maxCoeff(&axis);
    const std::uint32_t mid = begin + (end - begin) / 2;
    std::nth_element(order_.begin() + begin, order_.begin() + mid, order_.begin() + end,
                     [&](std::uint32_t x, std::uint32_t y) { return centroid_[x][axis] < centroid_[y][axis]; });
    const auto left = static_cast<std::uint32_t>(nodes_.size());
    nodes_.emplace_back();
    nodes_.emplace_back();
    nodes_[index].first = left;
    build(left, begin, mid);
    build(left + 1, mid, end);
  }

  const std::vector<Triangle>& triangles_;
  std::vector<std::uint32_t> order_;
  std::vector<Eigen::Vector3f> centroid_;
  std::vector<Node> nodes_;
};

std::vector<float> point_distances(const Samples& s, const PointCloud& cloud, const std::vector<std::size_t>& which) {
  std::vector<float> out(which.size(), 0.0f);
  if (s.triangles.empty()) return out;
  const TriangleBvh bvh(s.triangles);  // serial build: overlaps the surface side (surface_distances)
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, which.size(), 1024), [&](const auto& range) {
    for (std::size_t i = range.begin(); i != range.end(); ++i)
      out[i] = std::sqrt(bvh.nearest_squared(cloud.positions()[which[i]]));
  });
  return out;
}

// All points, or a seeded random subset of max_points of them (in index order).
std::vector<std::size_t> chosen_points(std::size_t n, const SurfaceDistanceOptions& o) {
  std::vector<std::size_t> idx(n);
  for (std::size_t i = 0; i < n; ++i) idx[i] = i;
  if (o.max_points == 0 || n <= o.max_points) return idx;
  Rng rng(o.seed + 1);
  for (std::size_t i = 0; i < o.max_points; ++i) std::swap(idx[i], idx[i + rng.below(n - i)]);
  idx.resize(o.max_points);
  std::sort(idx.begin(), idx.end());
  return idx;
}

}  // namespace

std::vector<float> point_to_surface_distances(const std::vector<Mesh>& meshes, const PointCloud& cloud,
                                              const SurfaceDistanceOptions& options) {
  std::vector<std::size_t> all(cloud.size());
  for (std::size_t i = 0; i < all.size(); ++i) all[i] = i;
  return point_distances(sample_surface(meshes, cloud.origin(), options, false), cloud, all);
}

SurfaceDistances surface_distances(const std::vector<Mesh>& meshes, const PointCloud& cloud,
                                   const SurfaceDistanceOptions& options) {
  return surface_distances(meshes, cloud, nullptr, options);
}

SurfaceDistances surface_distances(const std::vector<Mesh>& meshes, const PointCloud& cloud, const KdTree* cloud_tree,
                                   const SurfaceDistanceOptions& options) {
  SurfaceDistances r;
  r.points = cloud.size();
  Samples s = sample_surface(meshes, cloud.origin(), options, false);
  r.surface_area = s.area;
  if (s.triangles.empty() || !(s.area > 0.0) || cloud.empty()) {
    add_samples(s, options);
    r.samples = s.points.size();
    r.spacing = s.spacing;
    return r;
  }
  // The two directions are independent, and each has a serial part (the BVH build; the
  // sampling): run side by side.
  auto points_side = [&] {
    const std::vector<std::size_t> which = chosen_points(cloud.size(), options);
    r.points_measured = which.size();
    const std::vector<float> pd = point_distances(s, cloud, which);
    std::vector<std::pair<float, float>> pv(pd.size());
    double sum = 0.0;
    std::size_t near = 0;
    for (std::size_t i = 0; i < pd.size(); ++i) {
      pv[i] = {pd[i], 1.0f};
      sum += pd[i];
      if (pd[i] < options.near_threshold) ++near;
      r.points_max = std::max(r.points_max, static_cast<double>(pd[i]));
    }
    r.points_mean = sum / static_cast<double>(pd.size());
    r.points_near_share = static_cast<double>(near) / static_cast<double>(pd.size());
    std::tie(r.points_median, r.points_p95) = median_and_p95(std::move(pv));
  };
  auto surface_side = [&] {
    add_samples(s, options);
    r.samples = s.points.size();
    r.spacing = s.spacing;
    if (s.points.empty()) return;
    KdTree own;
    const KdTree* tree = cloud_tree;
    if (!tree || tree->size() == 0) {
      own.build(cloud.positions());
      tree = &own;
    }
    std::vector<float> sd(s.points.size());
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, s.points.size(), 4096), [&](const auto& range) {
      for (std::size_t i = range.begin(); i != range.end(); ++i) sd[i] = std::sqrt(tree->nearest(s.points[i]).second);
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
    std::tie(r.surface_median, r.surface_p95) = median_and_p95(std::move(sv));
  };
  // The points side reads only s.triangles, which the surface side does not change.
  tbb::parallel_invoke(points_side, surface_side);
  return r;
}

}  // namespace treerecon
