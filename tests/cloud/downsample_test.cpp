#include <gtest/gtest.h>

#include <cmath>

#include "treerecon/cloud/downsample.h"
#include "treerecon/cloud/kd_tree.h"
#include "treerecon/cloud/normals.h"
#include "treerecon/core/error.h"
#include "treerecon/core/random.h"

namespace treerecon {
namespace {

// 10 x 10 x 10 cells of 0.1: each holds its exact centre and 3 jittered points around it.
PointCloud grid_cloud() {
  PointCloud c;
  Rng rng(4);
  for (int i = 0; i < 10; ++i) {
    for (int j = 0; j < 10; ++j) {
      for (int k = 0; k < 10; ++k) {
        const Eigen::Vector3d centre((i + 0.5) * 0.1, (j + 0.5) * 0.1, (k + 0.5) * 0.1);
        c.positions().push_back(centre.cast<float>());
        c.colors().push_back({10, 20, 30});
        for (int r = 0; r < 3; ++r) {
          const Eigen::Vector3d d(rng.uniform(-0.04, 0.04), rng.uniform(-0.04, 0.04), rng.uniform(-0.04, 0.04));
          c.positions().push_back((centre + d).cast<float>());
          c.colors().push_back({40, 50, 60});
        }
      }
    }
  }
  return c;
}

TEST(Voxel, CountsOnAGridAlignedCloud) {
  const PointCloud c = grid_cloud();
  ASSERT_EQ(c.size(), 4000u);
  EXPECT_EQ(voxel_downsample(c, 0.1, VoxelMode::Average).size(), 1000u);
  EXPECT_EQ(voxel_downsample(c, 0.2, VoxelMode::Average).size(), 125u);
  EXPECT_EQ(voxel_downsample(c, 0.5, VoxelMode::Closest).size(), 8u);
  EXPECT_EQ(voxel_downsample(c, 5.0, VoxelMode::Average).size(), 1u);
  EXPECT_EQ(count_voxels(c, 0.1), 1000u);
  EXPECT_EQ(count_voxels(c, 0.2), 125u);
}

TEST(Voxel, ClosestPicksTheCentreAverageMeans) {
  const PointCloud c = grid_cloud();
  const PointCloud closest = voxel_downsample(c, 0.1, VoxelMode::Closest);
  ASSERT_EQ(closest.colors().size(), 1000u);
  for (std::size_t i = 0; i < closest.size(); ++i) {
    const Eigen::Vector3f p = closest.positions()[i];
    const Eigen::Vector3f cell = (p / 0.1f).array().floor();
    EXPECT_LT((p - (cell.array() + 0.5f).matrix() * 0.1f).norm(), 1e-5f);
    EXPECT_EQ(closest.colors()[i][0], 10);
  }
  const PointCloud avg = voxel_downsample(c, 1.0, VoxelMode::Average);
  ASSERT_EQ(avg.size(), 1u);
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const auto& p : c.positions()) mean += p.cast<double>();
  mean /= 4000.0;
  EXPECT_LT((avg.positions()[0].cast<double>() - mean).norm(), 1e-6);
  EXPECT_EQ(avg.colors()[0][0], 33);  // (10 + 3 * 40) / 4 = 32.5 -> 33
}

TEST(Voxel, DeterministicAndOriginKept) {
  PointCloud c = grid_cloud();
  c.set_origin(Eigen::Vector3d(1000, 2000, 3));
  const PointCloud a = voxel_downsample(c, 0.07, VoxelMode::Average);
  const PointCloud b = voxel_downsample(c, 0.07, VoxelMode::Average);
  EXPECT_EQ(a.positions(), b.positions());
  EXPECT_EQ(a.origin(), c.origin());
}

TEST(Voxel, BadSizes) {
  const PointCloud c = grid_cloud();
  EXPECT_THROW(voxel_downsample(c, 0.0, VoxelMode::Average), InputError);
  EXPECT_THROW(voxel_downsample(c, 1e-9, VoxelMode::Average), InputError);
}

TEST(Voxel, SizeForCount) {
  // A 2 m x 2 m sheet at 5 mm: 160 000 points; ask for ~10 000.
  PointCloud c;
  for (int i = 0; i < 400; ++i) {
    for (int j = 0; j < 400; ++j) c.positions().emplace_back(0.005f * i, 0.005f * j, 0.0f);
  }
  const double s = voxel_size_for_count(c, 0.005, 10000);
  const std::size_t n = count_voxels(c, s);
  EXPECT_GT(n, 8000u);
  EXPECT_LT(n, 12000u);
  EXPECT_EQ(voxel_size_for_count(c, 0.005, 200000), 0.0);
}

TEST(Normals, CylinderOutward) {
  PointCloud c;
  Rng rng(6);
  for (int i = 0; i < 10000; ++i) {
    const double a = rng.uniform(0, 2 * M_PI), z = rng.uniform(0, 2.0);
    c.positions().emplace_back(static_cast<float>(0.2 * std::cos(a) + 3.0), static_cast<float>(0.2 * std::sin(a) - 1.0),
                               static_cast<float>(z));
  }
  KdTree tree(c.positions());
  estimate_normals(c, tree, 16);
  const Eigen::Vector2f axis = trunk_axis_xy(c);
  EXPECT_NEAR(axis.x(), 3.0f, 0.02f);
  EXPECT_NEAR(axis.y(), -1.0f, 0.02f);
  orient_normals_outward(c, axis, 0.01f);
  std::size_t outward = 0;
  for (std::size_t i = 0; i < c.size(); ++i) {
    const Eigen::Vector3f radial =
        Eigen::Vector3f(c.positions()[i].x() - 3.0f, c.positions()[i].y() + 1.0f, 0.0f).normalized();
    EXPECT_NEAR(c.normals()[i].norm(), 1.0f, 1e-4f);
    outward += c.normals()[i].dot(radial) > 0.95f ? 1 : 0;
  }
  EXPECT_GE(outward, 9900u);
}

}  // namespace
}  // namespace treerecon
