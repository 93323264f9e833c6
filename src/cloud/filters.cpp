#include "debug_optimize.h"  // first: see there
#include "treerecon/cloud/filters.h"

#include <algorithm>
#include <cmath>
#include <numeric>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>
#include <tbb/parallel_sort.h>

#include "treerecon/core/error.h"
#include "treerecon/core/union_find.h"
#include "treerecon/core/random.h"

namespace treerecon {

std::size_t drop_non_finite(PointCloud& cloud) {
  const auto& p = cloud.positions();
  std::size_t bad = 0;
  for (const auto& v : p) bad += v.allFinite() ? 0 : 1;
  if (bad == 0) return 0;
  std::vector<bool> keep(p.size());
  for (std::size_t i = 0; i < p.size(); ++i) keep[i] = p[i].allFinite();
  cloud.filter(keep);
  return bad;
}

double estimate_spacing(const KdTree& tree, std::size_t samples, std::uint64_t seed) {
  const std::size_t n = tree.size();
  if (n < 2) return 0.0;
  const auto& pts = tree.points();
  std::vector<std::uint32_t> picks;
  if (n <= samples) {
    picks.resize(n);
    std::iota(picks.begin(), picks.end(), 0u);
  } else {
    Rng rng(seed);
    picks.reserve(samples);
    for (std::size_t s = 0; s < samples; ++s) picks.push_back(static_cast<std::uint32_t>(rng.below(n)));
  }
  std::vector<float> nn(picks.size(), -1.0f);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, picks.size(), 64), [&](const auto& r) {
    constexpr std::size_t kMax = 16;  // enough to step over a few exact duplicates
    // The point and its nearest other first: a 2-nearest query costs a fraction of a 16-nearest
    // one, and gives the same first non-zero distance unless the nearest is a duplicate.
    constexpr std::size_t kFirst = 2;
    std::uint32_t idx[kMax];
    float d2[kMax];
    for (std::size_t s = r.begin(); s != r.end(); ++s) {
      std::size_t m = tree.knn(pts[picks[s]], kFirst, idx, d2);
      if (m == kFirst && !(d2[kFirst - 1] > 0.0f)) m = tree.knn(pts[picks[s]], kMax, idx, d2);
      for (std::size_t j = 0; j < m; ++j) {
        if (d2[j] > 0.0f) {
          nn[s] = std::sqrt(d2[j]);
          break;
        }
      }
    }
  });
  std::vector<float> valid;
  for (float d : nn) {
    if (d > 0.0f) valid.push_back(d);
  }
  if (valid.empty()) return 0.0;
  auto mid = valid.begin() + static_cast<std::ptrdiff_t>(valid.size() / 2);
  std::nth_element(valid.begin(), mid, valid.end());
  return *mid;
}

SorStats statistical_outlier_mask(const KdTree& tree, std::size_t k, double std_ratio, std::vector<bool>& keep) {
  const std::size_t n = tree.size();
  if (keep.size() != n) throw InternalError("statistical_outlier_mask", "mask size does not match the tree");
  SorStats stats;
  if (n < 2 || k == 0) return stats;
  std::vector<float> mean_dist(n, 0.0f);
  tree.for_each_knn(k, [&](std::uint32_t i, const std::uint32_t*, const float* d2, std::size_t m) {
    double s = 0.0;
    for (std::size_t j = 0; j < m; ++j) s += std::sqrt(static_cast<double>(d2[j]));
    mean_dist[i] = m ? static_cast<float>(s / static_cast<double>(m)) : 0.0f;
  });
  // Fixed-order reduction (blocked sums combined left to right) keeps results deterministic.
  constexpr std::size_t kBlock = 1 << 14;
  const std::size_t blocks = (n + kBlock - 1) / kBlock;
  std::vector<double> sum(blocks), sum2(blocks);
  tbb::parallel_for(std::size_t{0}, blocks, [&](std::size_t b) {
    double s = 0, s2 = 0;
    for (std::size_t i = b * kBlock; i < std::min(n, (b + 1) * kBlock); ++i) {
      s += mean_dist[i];
      s2 += static_cast<double>(mean_dist[i]) * mean_dist[i];
    }
    sum[b] = s;
    sum2[b] = s2;
  });
  double s = 0, s2 = 0;
  for (std::size_t b = 0; b < blocks; ++b) {
    s += sum[b];
    s2 += sum2[b];
  }
  stats.mean = s / static_cast<double>(n);
  const double var = std::max(0.0, s2 / static_cast<double>(n) - stats.mean * stats.mean);
  stats.stddev = n > 1 ? std::sqrt(var * static_cast<double>(n) / static_cast<double>(n - 1)) : 0.0;
  stats.threshold = stats.mean + std_ratio * stats.stddev;
  for (std::size_t i = 0; i < n; ++i) {
    if (keep[i] && mean_dist[i] > stats.threshold) {
      keep[i] = false;
      ++stats.removed;
    }
  }
  return stats;
}

std::size_t radius_outlier_mask(const KdTree& tree, double radius, std::size_t min_neighbours,
                                std::vector<bool>& keep) {
  const std::size_t n = tree.size();
  if (keep.size() != n) throw InternalError("radius_outlier_mask", "mask size does not match the tree");
  const auto& pts = tree.points();
  const auto& order = tree.leaf_order();
  std::vector<std::uint8_t> outlier(n, 0);
  // Counting only needs min_neighbours + 1 hits (the point itself is one): a k-NN query with
  // that k and a distance test is much cheaper than a full radius search in dense clouds.
  const std::size_t kq = std::min(n, min_neighbours + 1);
  const float r2 = static_cast<float>(radius * radius);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 2048), [&](const auto& r) {
    std::vector<std::uint32_t> idx(kq);
    std::vector<float> d2(kq);
    for (std::size_t o = r.begin(); o != r.end(); ++o) {
      const std::uint32_t i = order[o];
      if (!keep[i]) continue;
      const std::size_t m = tree.knn(pts[i], kq, idx.data(), d2.data());
      std::size_t within = 0;
      for (std::size_t j = 0; j < m; ++j) within += d2[j] < r2 ? 1 : 0;
      // `within` includes the point itself.
      if (within < min_neighbours + 1) outlier[i] = 1;
    }
  });
  std::size_t removed = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (outlier[i]) {
      keep[i] = false;
      ++removed;
    }
  }
  return removed;
}

std::vector<std::int32_t> cluster_labels(const KdTree& tree, double link_distance, const std::vector<bool>& keep) {
  const std::size_t n = tree.size();
  if (keep.size() != n) throw InternalError("cluster_labels", "mask size does not match the tree");
  const auto& pts = tree.points();
  const auto& order = tree.leaf_order();
  UnionFind uf(n);
  const float r = static_cast<float>(link_distance);
  // Blocks of queries in parallel, unions sequentially: edges of one block at a time in memory.
  constexpr std::size_t kBlock = 1 << 15;
  std::vector<std::vector<std::pair<std::uint32_t, std::uint32_t>>> edges;
  for (std::size_t start = 0; start < n; start += kBlock) {
    const std::size_t end = std::min(n, start + kBlock);
    constexpr std::size_t kSub = 1024;
    const std::size_t subs = (end - start + kSub - 1) / kSub;
    edges.assign(subs, {});
    tbb::parallel_for(std::size_t{0}, subs, [&](std::size_t s) {
      std::vector<KdTree::Match> found;
      auto& out = edges[s];
      for (std::size_t o = start + s * kSub; o < std::min(end, start + (s + 1) * kSub); ++o) {
        const std::uint32_t i = order[o];
        if (!keep[i]) continue;
        tree.radius(pts[i], r, found, false);
        for (const auto& [j, d2] : found) {
          if (j > i && keep[j]) out.emplace_back(i, j);
        }
      }
    });
    for (const auto& list : edges) {
      for (const auto& [a, b] : list) uf.unite(a, b);
    }
  }
  std::vector<std::int32_t> label(n, -1);
  std::vector<std::int32_t> root_label(n, -1);
  std::int32_t next = 0;
  for (std::size_t i = 0; i < n; ++i) {
    if (!keep[i]) continue;
    const std::uint32_t root = uf.find(static_cast<std::uint32_t>(i));
    if (root_label[root] < 0) root_label[root] = next++;
    label[i] = root_label[root];
  }
  return label;
}

std::vector<std::int32_t> grid_cluster_labels(const std::vector<Eigen::Vector3f>& points, double cell,
                                              const std::vector<bool>& keep) {
  const std::size_t n = points.size();
  if (keep.size() != n) throw InternalError("grid_cluster_labels", "mask size does not match the points");
  std::vector<std::int32_t> label(n, -1);
  if (!(cell > 0)) throw InternalError("grid_cluster_labels", "cell size must be positive");
  Eigen::AlignedBox3f box;
  for (std::size_t i = 0; i < n; ++i) {
    if (keep[i]) box.extend(points[i]);
  }
  if (box.isEmpty()) return label;
  constexpr std::int64_t kAxis = std::int64_t{1} << 21;
  // Coarsen the cell if the extent would overflow 21 bits per axis (never at sane spacings).
  double c = cell;
  while (static_cast<double>(box.sizes().maxCoeff()) / c + 3 >= static_cast<double>(kAxis)) c *= 2;
  auto cell_of = [&](const Eigen::Vector3f& p, int a) {
    return static_cast<std::int64_t>(std::floor((static_cast<double>(p[a]) - box.min()[a]) / c)) + 1;
  };
  auto pack = [](std::int64_t x, std::int64_t y, std::int64_t z) {
    return (static_cast<std::uint64_t>(z) << 42) | (static_cast<std::uint64_t>(y) << 21) | static_cast<std::uint64_t>(x);
  };
  std::vector<std::uint64_t> key(n, ~std::uint64_t{0});
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 8192), [&](const auto& r) {
    for (std::size_t i = r.begin(); i != r.end(); ++i) {
      if (keep[i]) key[i] = pack(cell_of(points[i], 0), cell_of(points[i], 1), cell_of(points[i], 2));
    }
  });
  std::vector<std::uint64_t> cells;
  cells.reserve(n / 4);
  for (std::size_t i = 0; i < n; ++i) {
    if (keep[i]) cells.push_back(key[i]);
  }
  tbb::parallel_sort(cells.begin(), cells.end());
  cells.erase(std::unique(cells.begin(), cells.end()), cells.end());
  auto index_of = [&](std::uint64_t k) -> std::int64_t {
    auto it = std::lower_bound(cells.begin(), cells.end(), k);
    return it != cells.end() && *it == k ? it - cells.begin() : -1;
  };
  UnionFind uf(cells.size());
  // Each cell links to its 13 "forward" neighbours (the other 13 link back to it).
  for (std::size_t ci = 0; ci < cells.size(); ++ci) {
    const auto x = static_cast<std::int64_t>(cells[ci] & (kAxis - 1));
    const auto y = static_cast<std::int64_t>((cells[ci] >> 21) & (kAxis - 1));
    const auto z = static_cast<std::int64_t>(cells[ci] >> 42);
    for (int dz = 0; dz <= 1; ++dz) {
      for (int dy = -1; dy <= 1; ++dy) {
        for (int dx = -1; dx <= 1; ++dx) {
          if (dz == 0 && (dy < 0 || (dy == 0 && dx <= 0))) continue;
          const std::int64_t j = index_of(pack(x + dx, y + dy, z + dz));
          if (j >= 0) uf.unite(static_cast<std::uint32_t>(ci), static_cast<std::uint32_t>(j));
        }
      }
    }
  }
  // Roots are the smallest cell index of their component, so they are labelled first.
  std::vector<std::int32_t> cell_label(cells.size(), -1);
  std::int32_t next = 0;
  for (std::size_t ci = 0; ci < cells.size(); ++ci) {
    const std::uint32_t root = uf.find(static_cast<std::uint32_t>(ci));
    cell_label[ci] = root == ci ? next++ : cell_label[root];
  }
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 8192), [&](const auto& r) {
    for (std::size_t i = r.begin(); i != r.end(); ++i) {
      if (keep[i]) label[i] = cell_label[static_cast<std::size_t>(index_of(key[i]))];
    }
  });
  return label;
}

ClusterStats small_cluster_mask(const std::vector<Eigen::Vector3f>& points, double cell, std::size_t min_size,
                                std::vector<bool>& keep, double min_fraction_of_largest) {
  ClusterStats stats;
  const std::vector<std::int32_t> label = grid_cluster_labels(points, cell, keep);
  std::int32_t count = 0;
  for (std::int32_t l : label) count = std::max(count, l + 1);
  std::vector<std::size_t> size(static_cast<std::size_t>(count), 0);
  for (std::int32_t l : label) {
    if (l >= 0) ++size[static_cast<std::size_t>(l)];
  }
  stats.clusters = size.size();
  std::size_t largest_label = 0;
  for (std::size_t c = 0; c < size.size(); ++c) {
    if (size[c] > stats.largest) {
      stats.largest = size[c];
      largest_label = c;
    }
  }
  stats.min_size = std::max(min_size, static_cast<std::size_t>(min_fraction_of_largest * static_cast<double>(stats.largest)));
  std::vector<std::uint8_t> drop(size.size(), 0);
  for (std::size_t c = 0; c < size.size(); ++c) {
    if (size[c] < stats.min_size && c != largest_label) {
      drop[c] = 1;
      ++stats.removed_clusters;
    }
  }
  for (std::size_t i = 0; i < label.size(); ++i) {
    if (label[i] >= 0 && drop[static_cast<std::size_t>(label[i])]) {
      keep[i] = false;
      ++stats.removed;
    }
  }
  return stats;
}

}  // namespace treerecon
