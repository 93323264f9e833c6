#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cmath>

#include "treerecon/cloud/filters.h"
#include "treerecon/cloud/kd_tree.h"
#include "treerecon/cloud/synthetic.h"
#include "treerecon/core/random.h"

namespace treerecon {
namespace {

std::vector<Eigen::Vector3f> random_points(std::size_t n, std::uint64_t seed) {
  Rng rng(seed);
  std::vector<Eigen::Vector3f> p(n);
  for (auto& v : p) v = Eigen::Vector3d(rng.uniform(), rng.uniform(), rng.uniform()).cast<float>();
  return p;
}

TEST(KdTree, KnnMatchesBruteForce) {
  const auto pts = random_points(2000, 7);
  KdTree tree(pts);
  ASSERT_EQ(tree.size(), 2000u);
  const auto queries = random_points(200, 8);
  std::vector<std::uint32_t> idx;
  std::vector<float> d2;
  for (const auto& q : queries) {
    std::vector<std::pair<float, std::uint32_t>> all;
    for (std::uint32_t i = 0; i < pts.size(); ++i) all.emplace_back((pts[i] - q).squaredNorm(), i);
    std::sort(all.begin(), all.end());
    ASSERT_EQ(tree.knn(q, 10, idx, d2), 10u);
    for (std::size_t j = 0; j < 10; ++j) {
      EXPECT_EQ(idx[j], all[j].second);
      EXPECT_FLOAT_EQ(d2[j], all[j].first);
    }
    const float r = 0.5f * (std::sqrt(all[24].first) + std::sqrt(all[25].first));  // between the 25th and 26th
    std::vector<KdTree::Match> found;
    tree.radius(q, r, found);
    EXPECT_EQ(found.size(), 25u);
    EXPECT_EQ(tree.nearest(q).first, all[0].second);
  }
}

TEST(KdTree, ForEachKnnExcludesSelfAndIsDeterministic) {
  auto pts = random_points(3000, 9);
  pts.push_back(pts[5]);  // an exact duplicate
  KdTree tree(pts);
  std::vector<std::uint32_t> a, b;
  std::vector<float> da, db;
  tree.all_knn(6, a, da);
  tree.all_knn(6, b, db);
  EXPECT_EQ(a, b);
  EXPECT_EQ(da, db);
  for (std::uint32_t i = 0; i < pts.size(); ++i) {
    for (std::size_t j = 0; j < 6; ++j) EXPECT_NE(a[i * 6 + j], i);
  }
  // The duplicate's nearest other point is its twin, at distance 0.
  EXPECT_EQ(a[5 * 6], pts.size() - 1);
  EXPECT_EQ(da[5 * 6], 0.0f);
  // Brute-force check of one row.
  std::vector<std::pair<float, std::uint32_t>> all;
  for (std::uint32_t i = 0; i < pts.size(); ++i) {
    if (i != 100) all.emplace_back((pts[i] - pts[100]).squaredNorm(), i);
  }
  std::sort(all.begin(), all.end());
  for (std::size_t j = 0; j < 6; ++j) EXPECT_EQ(a[100 * 6 + j], all[j].second);
}

TEST(KdTree, ForEachKnnBoundedSearchGivesThePlainQueriesNeighboursWithTies) {
  // A unit lattice (equal distances everywhere, so ties at the k-th place are the rule), some
  // points doubled, and a sparse random scatter around it. for_each_knn bounds each search by
  // the previous query's k-th distance; it must give exactly the unbounded single queries'
  // neighbours, in their order (ties in the search's visiting order), self left out.
  std::vector<Eigen::Vector3f> pts;
  for (int x = 0; x < 14; ++x) {
    for (int y = 0; y < 12; ++y) {
      for (int z = 0; z < 6; ++z) pts.emplace_back(static_cast<float>(x), static_cast<float>(y), static_cast<float>(z));
    }
  }
  for (std::size_t i = 0; i < pts.size(); i += 7) pts.push_back(pts[i]);  // duplicates
  Rng rng(21);
  for (int i = 0; i < 300; ++i) {
    pts.emplace_back(Eigen::Vector3d(rng.uniform(-5, 19), rng.uniform(-5, 17), rng.uniform(-5, 11)).cast<float>());
  }
  const KdTree tree(pts);
  for (std::size_t k : {6u, 26u, 64u}) {
    std::atomic<std::size_t> rows = 0, checked_ties = 0;  // the visits run in parallel
    tree.for_each_knn(k, [&](std::uint32_t i, const std::uint32_t* got, const float* got_d2, std::size_t m) {
      std::vector<std::uint32_t> idx;
      std::vector<float> d2;
      tree.knn(pts[i], k + 1, idx, d2);
      std::vector<std::uint32_t> want;
      std::vector<float> want_d2;
      bool self = false;
      for (std::size_t j = 0; j < idx.size(); ++j) {
        if (idx[j] == i && !self) {
          self = true;
          continue;
        }
        want.push_back(idx[j]);
        want_d2.push_back(d2[j]);
      }
      want.resize(k);
      want_d2.resize(k);
      ASSERT_EQ(m, k);
      EXPECT_EQ(std::vector<std::uint32_t>(got, got + m), want) << "point " << i << ", k " << k;
      EXPECT_EQ(std::vector<float>(got_d2, got_d2 + m), want_d2);
      if (d2[k] == d2[k - 1]) ++checked_ties;
      ++rows;
    });
    EXPECT_EQ(rows.load(), pts.size());
    EXPECT_GT(checked_ties.load(), pts.size() / 4) << "the fixture should tie at the k-th place often";
  }
}

TEST(KdTree, SmallAndEmpty) {
  std::vector<Eigen::Vector3f> none;
  KdTree empty(none);
  std::vector<std::uint32_t> idx;
  std::vector<float> d2;
  EXPECT_EQ(empty.knn(Eigen::Vector3f::Zero(), 3, idx, d2), 0u);
  std::vector<Eigen::Vector3f> two{{0, 0, 0}, {1, 0, 0}};
  KdTree t(two);
  EXPECT_EQ(t.knn(Eigen::Vector3f::Zero(), 5, idx, d2), 2u);
}

TEST(Filters, SpacingOfAGrid) {
  std::vector<Eigen::Vector3f> grid;
  for (int i = 0; i < 60; ++i) {
    for (int j = 0; j < 60; ++j) grid.emplace_back(0.01f * static_cast<float>(i), 0.01f * static_cast<float>(j), 0.0f);
  }
  // Duplicates must not pull the spacing to 0.
  const std::size_t n = grid.size();
  for (std::size_t i = 0; i < n; i += 2) grid.push_back(grid[i]);
  KdTree tree(grid);
  EXPECT_NEAR(estimate_spacing(tree), 0.01, 1e-5);
}

TEST(Filters, DropNonFinite) {
  PointCloud c;
  c.positions() = {{0, 0, 0}, {NAN, 0, 0}, {1, 1, 1}, {0, INFINITY, 0}};
  c.intensity() = {1, 2, 3, 4};
  EXPECT_EQ(drop_non_finite(c), 2u);
  ASSERT_EQ(c.size(), 2u);
  EXPECT_EQ(c.intensity()[1], 3.0f);
}

// A tree with planted outliers that are at least 0.3 m from every tree point.
struct Planted {
  PointCloud cloud;
  std::size_t inliers = 0;
};
Planted tree_with_outliers(std::size_t outliers, double leaf_fraction = 0.2) {
  SyntheticTreeOptions o;
  o.points = 20000;
  o.noise = 0.002;
  o.leaf_fraction = leaf_fraction;
  Planted p{synthetic_tree(o), 0};
  p.inliers = p.cloud.size();
  KdTree tree(p.cloud.positions());
  const Aabb3f box = p.cloud.bounds();
  Rng rng(3);
  std::vector<Eigen::Vector3f> extra;
  while (extra.size() < outliers) {
    Eigen::Vector3f q;
    for (int a = 0; a < 3; ++a) q[a] = static_cast<float>(rng.uniform(box.min()[a] - 0.5, box.max()[a] + 0.5));
    if (tree.nearest(q).second > 0.09f) extra.push_back(q);
  }
  for (const auto& q : extra) p.cloud.positions().push_back(q);
  return p;
}

TEST(Filters, StatisticalOutliersRemoved) {
  Planted p = tree_with_outliers(300);
  KdTree tree(p.cloud.positions());
  std::vector<bool> keep(p.cloud.size(), true);
  const SorStats st = statistical_outlier_mask(tree, 16, 2.0, keep);
  std::size_t outliers_left = 0, inliers_lost = 0;
  for (std::size_t i = 0; i < keep.size(); ++i) {
    if (i < p.inliers) inliers_lost += keep[i] ? 0 : 1;
    else outliers_left += keep[i] ? 1 : 0;
  }
  EXPECT_EQ(outliers_left, 0u);
  // Stated rate: SOR (k 16, 2 sd) loses at most 2 % of the inliers of this tree.
  EXPECT_LE(static_cast<double>(inliers_lost), 0.02 * static_cast<double>(p.inliers));
  EXPECT_EQ(st.removed, inliers_lost + 300);
  EXPECT_GT(st.threshold, st.mean);
}

// Radius removal judges density, so it is stated on wood only: sparse leaf clumps lose more.
TEST(Filters, RadiusOutliers) {
  Planted p = tree_with_outliers(100, 0.0);
  KdTree tree(p.cloud.positions());
  const double s = estimate_spacing(tree);
  std::vector<bool> keep(p.cloud.size(), true);
  const std::size_t removed = radius_outlier_mask(tree, 4 * s, 4, keep);
  std::size_t outliers_left = 0, inliers_lost = 0;
  for (std::size_t i = 0; i < keep.size(); ++i) {
    if (i < p.inliers) inliers_lost += keep[i] ? 0 : 1;
    else outliers_left += keep[i] ? 1 : 0;
  }
  EXPECT_EQ(outliers_left, 0u);
  EXPECT_LE(static_cast<double>(inliers_lost), 0.02 * static_cast<double>(p.inliers));
  EXPECT_EQ(removed, inliers_lost + 100);
}

TEST(Filters, SmallClustersDropped) {
  SyntheticTreeOptions o;
  o.points = 20000;
  PointCloud c = synthetic_tree(o);
  const std::size_t n = c.size();
  // Five clumps of 6 points, far from the tree and from each other.
  for (int k = 0; k < 5; ++k) {
    for (int j = 0; j < 6; ++j) c.positions().emplace_back(5.0f + 2.0f * static_cast<float>(k), 0.01f * static_cast<float>(j), 1.0f);
  }
  KdTree tree(c.positions());
  const double s = estimate_spacing(tree);
  std::vector<bool> keep(c.size(), true);
  const ClusterStats st = small_cluster_mask(c.positions(), 4 * s, 10, keep);
  EXPECT_EQ(st.removed, 30u);
  EXPECT_EQ(st.removed_clusters, 5u);
  EXPECT_EQ(st.largest, n);
  for (std::size_t i = 0; i < n; ++i) ASSERT_TRUE(keep[i]) << i;
}

TEST(Filters, ExactEuclideanClusters) {
  // Five clumps of 6 points 1 cm apart, 2 m from each other; the first point of clump 1
  // masked out.
  std::vector<Eigen::Vector3f> pts;
  for (int k = 0; k < 5; ++k) {
    for (int j = 0; j < 6; ++j) pts.emplace_back(2.0f * static_cast<float>(k), 0.01f * static_cast<float>(j), 0.0f);
  }
  KdTree tree(pts);
  std::vector<bool> keep(pts.size(), true);
  keep[6] = false;
  const auto labels = cluster_labels(tree, 0.015, keep);
  const auto grid = grid_cluster_labels(pts, 0.015, keep);
  for (std::size_t i = 0; i < pts.size(); ++i) {
    const std::int32_t want = i == 6 ? -1 : static_cast<std::int32_t>(i / 6);
    EXPECT_EQ(labels[i], want) << i;
    EXPECT_EQ(grid[i], want) << i;
  }
  // A 2 cm gap: the exact 1.5 cm graph splits there; the grid (cells of 1.5 cm, which link
  // up to 2 sqrt(3) cells) does not.
  keep[6] = true;
  keep[7] = false;
  const auto split = cluster_labels(tree, 0.015, keep);
  EXPECT_NE(split[6], split[8]);
  EXPECT_EQ(split[8], split[11]);
  const auto coarse = grid_cluster_labels(pts, 0.015, keep);
  EXPECT_EQ(coarse[6], coarse[8]);
}

}  // namespace
}  // namespace treerecon
