#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <numbers>

#include "../test_util.h"
#include "treerecon/core/cylinder_model.h"
#include "treerecon/core/error.h"
#include "treerecon/io/qsm_io.h"

using namespace treerecon;

namespace {

// Stem: 0 -> 1 m -> 2 m (radius 0.1 everywhere); a branch from the 1 m node to (1, 0, 1).
Skeleton y_tree() {
  Skeleton s;
  const int a = s.add_node({0, 0, 0}, 0.1, -1);
  const int b = s.add_node({0, 0, 1}, 0.1, a);
  s.add_node({0, 0, 2}, 0.1, b);
  s.add_node({1, 0, 1}, 0.02, b);
  return s;
}

}  // namespace

TEST(CylinderModel, FromSkeletonFollowsAxesAndLinksParents) {
  const CylinderModel m = CylinderModel::from_skeleton(y_tree());
  ASSERT_EQ(m.size(), 3u);
  const auto& c = m.cylinders();
  EXPECT_EQ(c[0].branch, 0);
  EXPECT_EQ(c[0].parent, -1);
  EXPECT_EQ(c[0].extension, 1);
  EXPECT_EQ(c[1].parent, 0);
  EXPECT_EQ(c[1].position_in_branch, 1);
  EXPECT_EQ(c[2].branch, 1);
  EXPECT_EQ(c[2].branch_order, 1);
  EXPECT_EQ(c[2].parent, 0);  // the stem cylinder ending at the junction
  EXPECT_NEAR(c[2].radius, 0.06, 1e-12);
  EXPECT_NEAR(c[2].axis.x(), 1.0, 1e-12);
  m.validate("test");
}

TEST(CylinderModel, SummaryHasVolumesDbhAndCounts) {
  const TreeSummary s = CylinderModel::from_skeleton(y_tree()).summary();
  const double stem = std::numbers::pi * 0.01 * 2.0;
  const double branch = std::numbers::pi * 0.06 * 0.06 * 1.0;
  EXPECT_NEAR(s.trunk_volume, stem, 1e-12);
  EXPECT_NEAR(s.branch_volume, branch, 1e-12);
  EXPECT_NEAR(s.total_volume, stem + branch, 1e-12);
  EXPECT_NEAR(s.dbh, 0.2, 1e-12);
  EXPECT_NEAR(s.height, 2.0, 1e-12);
  EXPECT_EQ(s.branch_count, 1);
  EXPECT_EQ(s.max_branch_order, 1);
  ASSERT_EQ(s.volume_by_order.size(), 2u);
  EXPECT_NEAR(s.volume_by_order[1], branch, 1e-12);
}

TEST(QsmIo, RoundTripsAndUsesOneBasedIndices) {
  const std::string dir = test::temp_dir().string();
  const std::string path = dir + "/tree.csv";
  const CylinderModel m = CylinderModel::from_skeleton(y_tree());
  write_qsm(path, m);
  std::ifstream in(path);
  std::string header, first;
  std::getline(in, header);
  std::getline(in, first);
  EXPECT_EQ(header.substr(0, 14), "radius,length,");
  EXPECT_EQ(first, "0.1,1,0,0,0,0,0,1,0,2,1,0,1,NaN,NaN,0,0.1");
  const CylinderModel back = read_qsm(path);
  ASSERT_EQ(back.size(), 3u);
  EXPECT_EQ(back.cylinders()[2].parent, 0);
  EXPECT_EQ(back.cylinders()[2].branch_order, 1);
  EXPECT_NEAR(back.summary().total_volume, m.summary().total_volume, 1e-15);
  EXPECT_EQ(tree_summary_path(path), dir + "/tree_tree.csv");
  write_tree_summary(tree_summary_path(path), m.summary());
  std::ifstream sin(tree_summary_path(path));
  std::string l1, l2;
  std::getline(sin, l1);
  std::getline(sin, l2);
  EXPECT_EQ(l1, "quantity,value");
  EXPECT_EQ(l2.substr(0, 16), "total_volume_m3,");
}

TEST(QsmIo, BadRowsNameTheLine) {
  const std::string dir = test::temp_dir().string();
  const std::string path = dir + "/bad.csv";
  {
    std::ofstream out(path);
    out << "radius,length\n0.1,1,0,0,0,0,0,1,0,0,1,0,1\n0.1,x,0,0,1,0,0,1,1,0,1,0,2\n";
  }
  try {
    read_qsm(path);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("line 3, column 2: not a number: 'x'"), std::string::npos) << e.what();
  }
  {
    std::ofstream out(path);
    out << "0.1,1,0,0,0,0,0,1,5,0,1,0,1\n";
  }
  EXPECT_THROW(read_qsm(path), InputError);  // parent 5 of 1 cylinder
  {
    std::ofstream out(path);
  }
  EXPECT_THROW(read_qsm(path), InputError);
}
