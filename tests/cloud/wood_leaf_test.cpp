// Wood/leaf classification: a synthetic known answer (cylinders = wood, small discs = leaves),
// determinism, degenerate input, the class writer, the CLI option, and the labelled sapling.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <nlohmann/json.hpp>
#include <tbb/task_arena.h>

#include "test_util.h"
#include "treerecon/cloud/wood_leaf.h"
#include "treerecon/core/error.h"
#include "treerecon/core/random.h"
#include "treerecon/io/classified_cloud_io.h"
#include "treerecon/io/point_cloud_io.h"

namespace treerecon {
namespace {

namespace fs = std::filesystem;

struct Labelled {
  PointCloud cloud;
  std::vector<std::uint8_t> truth;  // kWoodClass / kLeafClass
};

// Balanced accuracy: the mean of wood recall and leaf recall.
struct Scores {
  double wood_recall = 0, leaf_recall = 0;
  double balanced() const { return 0.5 * (wood_recall + leaf_recall); }
};

Scores score(const std::vector<std::uint8_t>& predicted, const std::vector<std::uint8_t>& truth) {
  std::size_t wood = 0, leaf = 0, wood_hit = 0, leaf_hit = 0;
  for (std::size_t i = 0; i < truth.size(); ++i) {
    if (truth[i] == kWoodClass) {
      ++wood;
      wood_hit += predicted[i] == kWoodClass;
    } else {
      ++leaf;
      leaf_hit += predicted[i] == kLeafClass;
    }
  }
  return {wood ? double(wood_hit) / double(wood) : 0.0, leaf ? double(leaf_hit) / double(leaf) : 0.0};
}

Eigen::Vector3d perpendicular(const Eigen::Vector3d& a) {
  const Eigen::Vector3d t = std::abs(a.z()) < 0.9 ? Eigen::Vector3d::UnitZ() : Eigen::Vector3d::UnitX();
  return a.cross(t).normalized();
}

void add_point(Labelled& l, const Eigen::Vector3d& p, std::uint8_t c, double noise, Rng& rng) {
  l.cloud.add_world(p + noise * Eigen::Vector3d(rng.normal(), rng.normal(), rng.normal()));
  l.truth.push_back(c);
}

// A sapling-like scene: a trunk and four branches (cylinder surfaces, wood) and 80 leaf discs
// of random orientation around the branches; uniform density by area (1.6 mm mean nearest-
// neighbour distance, as the shared sapling), 0.3 mm Gaussian noise. The wood is thinner than
// the largest fine neighbourhood (k = 64, ~9 mm here), the regime the method is built for.
Labelled synthetic_scene(std::uint64_t seed) {
  Rng rng(seed);
  Labelled l;
  constexpr double kDensity = 100000;  // points per m2
  constexpr double kNoise = 0.0003;
  struct Cyl {
    Eigen::Vector3d base, axis;
    double length, radius;
  };
  std::vector<Cyl> cyls{{{0, 0, 0}, {0, 0, 1}, 1.0, 0.003}};
  for (int b = 0; b < 4; ++b) {
    const double az = b * 1.5708 + 0.3;
    cyls.push_back({{0, 0, 0.45 + 0.12 * b}, Eigen::Vector3d(std::cos(az), std::sin(az), 1.0).normalized(), 0.45, 0.002});
  }
  for (const Cyl& c : cyls) {
    const Eigen::Vector3d u = perpendicular(c.axis), v = c.axis.cross(u);
    const auto count = static_cast<std::size_t>(kDensity * 2 * M_PI * c.radius * c.length);
    for (std::size_t i = 0; i < count; ++i) {
      const double t = rng.uniform(0, c.length), a = rng.uniform(0, 2 * M_PI);
      add_point(l, c.base + t * c.axis + c.radius * (std::cos(a) * u + std::sin(a) * v), kWoodClass, kNoise, rng);
    }
  }
  constexpr int kLeaves = 80;
  constexpr double kLeafRadius = 0.02;
  for (int k = 0; k < kLeaves; ++k) {
    const Cyl& c = cyls[1 + static_cast<std::size_t>(k % 4)];
    const Eigen::Vector3d on = c.base + rng.uniform(0.1, 1.0) * c.length * c.axis;
    Eigen::Vector3d off(rng.normal(), rng.normal(), rng.normal());
    const Eigen::Vector3d centre = on + rng.uniform(0.03, 0.08) * off.normalized();
    Eigen::Vector3d n(rng.normal(), rng.normal(), rng.normal());
    n.normalize();
    const Eigen::Vector3d u = perpendicular(n), v = n.cross(u);
    const auto count = static_cast<std::size_t>(kDensity * M_PI * kLeafRadius * kLeafRadius);
    for (std::size_t i = 0; i < count; ++i) {
      const double r = kLeafRadius * std::sqrt(rng.uniform()), a = rng.uniform(0, 2 * M_PI);
      add_point(l, centre + r * (std::cos(a) * u + std::sin(a) * v), kLeafClass, kNoise, rng);
    }
  }
  return l;
}

TEST(WoodLeaf, SyntheticCylindersAndDiscs) {
  const Labelled l = synthetic_scene(3);
  const WoodLeafResult r = classify_wood_leaf(l.cloud, {}, Progress::silent());
  ASSERT_EQ(r.classes.size(), l.cloud.size());
  EXPECT_TRUE(r.classified);
  EXPECT_EQ(r.wood + r.leaf, l.cloud.size());
  const Scores s = score(r.classes, l.truth);
  EXPECT_GT(s.wood_recall, 0.85);
  EXPECT_GT(s.leaf_recall, 0.85);
  EXPECT_GT(s.balanced(), 0.9) << "wood recall " << s.wood_recall << ", leaf recall " << s.leaf_recall;
  // The mask keeps exactly the wood.
  const std::vector<bool> mask = r.wood_mask();
  EXPECT_EQ(static_cast<std::size_t>(std::count(mask.begin(), mask.end(), true)), r.wood);
}

TEST(WoodLeaf, DeterministicAcrossRunsAndThreads) {
  const Labelled l = synthetic_scene(5);
  const WoodLeafResult a = classify_wood_leaf(l.cloud, {}, Progress::silent());
  const WoodLeafResult b = classify_wood_leaf(l.cloud, {}, Progress::silent());
  WoodLeafResult c;
  tbb::task_arena one(1);
  one.execute([&] { c = classify_wood_leaf(l.cloud, {}, Progress::silent()); });
  EXPECT_EQ(a.classes, b.classes);
  EXPECT_EQ(a.classes, c.classes);
  EXPECT_GT(a.wood, 0u);
  EXPECT_GT(a.leaf, 0u);
}

TEST(WoodLeaf, EmptyAndTinyClouds) {
  const WoodLeafResult empty = classify_wood_leaf(PointCloud{}, {}, Progress::silent());
  EXPECT_TRUE(empty.classes.empty());
  EXPECT_FALSE(empty.classified);
  PointCloud tiny;
  for (int i = 0; i < 4; ++i) tiny.add_world(Eigen::Vector3d(i, 0, 0));
  const WoodLeafResult r = classify_wood_leaf(tiny, {}, Progress::silent());
  EXPECT_FALSE(r.classified);
  ASSERT_EQ(r.classes.size(), 4u);
  EXPECT_EQ(r.wood, 4u);  // unclassified = all wood, so "keep the wood" keeps everything
  // All points identical: no spacing, nothing to classify.
  PointCloud same;
  for (int i = 0; i < 50; ++i) same.add_world(Eigen::Vector3d(1, 2, 3));
  EXPECT_FALSE(classify_wood_leaf(same, {}, Progress::silent()).classified);
}

TEST(WoodLeaf, InvalidOptionsAndInputThrow) {
  const Labelled l = synthetic_scene(1);
  WoodLeafOptions o;
  o.scales = {};
  EXPECT_THROW(classify_wood_leaf(l.cloud, o, Progress::silent()), InputError);
  o = {};
  o.scales = {2, 16};
  EXPECT_THROW(classify_wood_leaf(l.cloud, o, Progress::silent()), InputError);
  o = {};
  o.linearity = 1.0;
  EXPECT_THROW(classify_wood_leaf(l.cloud, o, Progress::silent()), InputError);
  o = {};
  o.link_spacings = 0;
  EXPECT_THROW(classify_wood_leaf(l.cloud, o, Progress::silent()), InputError);
  PointCloud bad = l.cloud;
  bad.positions()[7].x() = std::nanf("");
  EXPECT_THROW(classify_wood_leaf(bad, {}, Progress::silent()), InputError);
}

TEST(WoodLeaf, WritesClassProperty) {
  const fs::path d = test::temp_dir();
  PointCloud c;
  for (int i = 0; i < 3; ++i) c.add_world(Eigen::Vector3d(i, 2 * i, 3 * i));
  const std::vector<std::uint8_t> classes{0, 1, 0};
  const std::string path = (d / "c.ply").string();
  write_classified_point_cloud(path, c, classes);
  std::ifstream in(path, std::ios::binary);
  std::string header, line;
  while (std::getline(in, line) && line != "end_header") header += line + "\n";
  EXPECT_NE(header.find("property uchar class\n"), std::string::npos) << header;
  // Body: 3 x (3 floats + 1 byte).
  std::vector<char> body((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  ASSERT_EQ(body.size(), 3u * 13u);
  for (std::size_t i = 0; i < 3; ++i) EXPECT_EQ(static_cast<std::uint8_t>(body[i * 13 + 12]), classes[i]);
  EXPECT_EQ(read_point_cloud(path).size(), 3u);  // readers skip the extra property
  EXPECT_THROW(write_classified_point_cloud((d / "c.xyz").string(), c, classes), InputError);
  EXPECT_THROW(write_classified_point_cloud(path, c, {0, 1}), InputError);
}

TEST(WoodLeaf, CloudCliClassesOut) {
  const fs::path d = test::temp_dir();
  const std::string cloud = test::fixture("fit/two_cylinders.xyz");
  const auto bad = test::run_cli("cloud " + cloud + " -o " + (d / "t.obj").string() + " --classes-out " +
                                 (d / "c.xyz").string());
  EXPECT_NE(bad.exit_code, 0);
  EXPECT_FALSE(fs::exists(d / "t.obj"));
  const auto r = test::run_cli("cloud " + cloud + " -o " + (d / "t.obj").string() + " --classes-out " +
                               (d / "c.ply").string() + " --report " + (d / "r.json").string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  ASSERT_TRUE(fs::exists(d / "c.ply"));
  std::ifstream rin(d / "r.json");
  const nlohmann::json report = nlohmann::json::parse(rin);
  const auto& m = report["metrics"]["classes"];
  const std::size_t wood = m["wood"].get<std::size_t>(), leaf = m["leaf"].get<std::size_t>();
  EXPECT_EQ(read_point_cloud((d / "c.ply").string()).size(), wood + leaf);
  EXPECT_GT(wood + leaf, 0u);
  // No assertion on the split: these bare cylinders (12 and 5 cm radius at 1.3 cm spacing) are
  // thicker than every scale and come out leaf (docs/wood-leaf.md, Limits).
  bool staged = false;
  for (const auto& s : report["stages"]) staged = staged || s["name"] == "classify";
  EXPECT_TRUE(staged);
}

// The labelled sapling (x y z nx ny nz class; class 0 stem, 1 leaf): only xyz go in.
TEST(WoodLeaf, SaplingBalancedAccuracy) {
  const std::string path = test::shared_data("clouds/ginkgo_poplar_sapling.txt");
  TREERECON_REQUIRE_SHARED(path);
  PointCloud cloud = read_point_cloud(path);
  cloud.normals().clear();  // the file's normals are not an input
  std::vector<std::uint8_t> truth;
  std::ifstream in(path);
  std::string line;
  while (std::getline(in, line)) {
    std::istringstream s(line);
    double v[7];
    for (double& x : v) s >> x;
    ASSERT_TRUE(s) << line;
    truth.push_back(v[6] == 0 ? kWoodClass : kLeafClass);
  }
  ASSERT_EQ(truth.size(), cloud.size());
  const WoodLeafResult r = classify_wood_leaf(cloud, {}, Progress::silent());
  const Scores s = score(r.classes, truth);
  EXPECT_GE(s.balanced(), 0.9) << "wood recall " << s.wood_recall << ", leaf recall " << s.leaf_recall;
  // Measured 0.997 / 0.948 (docs/wood-leaf.md): a guard against silent regressions too.
  EXPECT_GE(s.wood_recall, 0.9);
  EXPECT_GE(s.leaf_recall, 0.9);
}

}  // namespace
}  // namespace treerecon
