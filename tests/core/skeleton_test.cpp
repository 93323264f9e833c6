#include "treerecon/core/skeleton.h"

#include <gtest/gtest.h>

#include "treerecon/core/error.h"

namespace treerecon {
namespace {

// A Y: stem 0-1-2, at 2 a long branch 3-4 (continues) and a short one 5.
Skeleton y_tree() {
  Skeleton s;
  const int n0 = s.add_node({0, 0, 0}, 0.2, -1);
  const int n1 = s.add_node({0, 0, 1}, 0.18, n0);
  const int n2 = s.add_node({0, 0, 2}, 0.15, n1);
  const int n3 = s.add_node({0.2, 0, 3}, 0.1, n2);
  s.add_node({0.3, 0, 4}, 0.05, n3);
  s.add_node({-0.5, 0, 2.3}, 0.04, n2);
  return s;
}

TEST(Skeleton, CountsAndLength) {
  const Skeleton s = y_tree();
  EXPECT_EQ(s.size(), 6u);
  EXPECT_EQ(s.root(), 0);
  EXPECT_EQ(s.tip_count(), 2);
  EXPECT_EQ(s.junction_count(), 1);
  const double expected = 1 + 1 + std::sqrt(0.04 + 1) + std::sqrt(0.01 + 1) + std::sqrt(0.25 + 0.09);
  EXPECT_NEAR(s.total_length(), expected, 1e-12);
  EXPECT_NO_THROW(s.validate("y"));
}

TEST(Skeleton, AxesFollowTheLongerChild) {
  const auto axes = y_tree().axes();
  ASSERT_EQ(axes.size(), 2u);
  EXPECT_EQ(axes[0].nodes, (std::vector<int>{0, 1, 2, 3, 4}));
  EXPECT_EQ(axes[0].order, 0);
  EXPECT_EQ(axes[1].nodes, (std::vector<int>{2, 5}));
  EXPECT_EQ(axes[1].order, 1);
  EXPECT_EQ(axes[1].parent_branch, 0);
}

TEST(Skeleton, BranchesSplitAtJunctions) {
  const auto br = y_tree().branches();
  ASSERT_EQ(br.size(), 3u);
  EXPECT_EQ(br[0].nodes, (std::vector<int>{0, 1, 2}));
  EXPECT_EQ(br[1].nodes, (std::vector<int>{2, 3, 4}));
  EXPECT_EQ(br[1].order, 0);
  EXPECT_EQ(br[2].nodes, (std::vector<int>{2, 5}));
  EXPECT_EQ(br[2].order, 1);
  EXPECT_EQ(br[2].parent_branch, 0);
}

TEST(Skeleton, FromParentsRejectsBadGraphs) {
  const std::vector<Eigen::Vector3d> p{{0, 0, 0}, {0, 0, 1}, {0, 0, 2}};
  const std::vector<double> r{0.1, 0.1, 0.1};
  EXPECT_NO_THROW(Skeleton::from_parents(p, r, {-1, 0, 1}, "ok"));
  try {
    Skeleton::from_parents(p, r, {-1, -1, 1}, "two.json");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_STREQ(e.what(), "two.json: several roots: node 0 and node 1 both have parent -1");
  }
  try {
    Skeleton::from_parents(p, r, {-1, 2, 1}, "cycle.json");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_STREQ(e.what(), "cycle.json: cycle in the parent links through node 1");
  }
  EXPECT_THROW(Skeleton::from_parents(p, r, {2, 0, 1}, "noroot"), InputError);
  EXPECT_THROW(Skeleton::from_parents(p, {0.1, -0.1, 0.1}, {-1, 0, 1}, "neg"), InputError);
  EXPECT_THROW(Skeleton::from_parents({{0, 0, 0}, {0, NAN, 1}, {0, 0, 2}}, r, {-1, 0, 1}, "nan"), InputError);
  EXPECT_THROW(Skeleton::from_parents(p, r, {-1, 0, 7}, "range"), InputError);
  EXPECT_THROW(Skeleton::from_parents({}, {}, {}, "empty"), InputError);
}

}  // namespace
}  // namespace treerecon
