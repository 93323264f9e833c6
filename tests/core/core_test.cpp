#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "test_util.h"
#include "treerecon/core/error.h"
#include "treerecon/core/file.h"
#include "treerecon/core/mesh.h"
#include "treerecon/core/point_cloud.h"
#include "treerecon/core/random.h"
#include "treerecon/core/report.h"

namespace treerecon {
namespace {

TEST(Rng, SameSeedSameSequenceAndStatistics) {
  Rng a(42), b(42), c(43);
  for (int i = 0; i < 100; ++i) EXPECT_EQ(a.next(), b.next());
  EXPECT_NE(Rng(42).next(), c.next());
  Rng r(7);
  double sum = 0, sum2 = 0;
  const int n = 200000;
  for (int i = 0; i < n; ++i) {
    const double x = r.normal(1.0, 2.0);
    sum += x;
    sum2 += x * x;
  }
  const double mean = sum / n;
  EXPECT_NEAR(mean, 1.0, 0.02);
  EXPECT_NEAR(std::sqrt(sum2 / n - mean * mean), 2.0, 0.02);
  for (int i = 0; i < 1000; ++i) EXPECT_LT(r.below(10), 10u);
}

TEST(PointCloud, OriginKeepsMillimetresAtUtmScale) {
  PointCloud c;
  c.set_origin({500000.0, 5000000.0, 100.0});
  c.add_world({500012.3456, 5000007.8912, 101.5});
  EXPECT_NEAR(c.world(0).x(), 500012.3456, 1e-5);
  EXPECT_NEAR(c.world(0).y(), 5000007.8912, 1e-5);
  c.set_origin({500010.0, 5000000.0, 100.0});
  EXPECT_NEAR(c.world(0).x(), 500012.3456, 1e-5);
}

TEST(PointCloud, FilterAndValidate) {
  PointCloud c;
  for (int i = 0; i < 5; ++i) c.add_world({double(i), 0, 0});
  c.intensity() = {0, 1, 2, 3, 4};
  c.filter({true, false, true, false, true});
  ASSERT_EQ(c.size(), 3u);
  EXPECT_EQ(c.intensity(), (std::vector<float>{0, 2, 4}));
  EXPECT_NO_THROW(c.validate("c"));
  c.positions()[1].y() = NAN;
  EXPECT_THROW(c.validate("c"), InputError);
}

TEST(Mesh, AppendMergesMaterialsByName) {
  Mesh a;
  a.positions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}};
  a.indices = {0, 1, 2};
  a.submeshes = {{a.material_index("bark"), 0, 3}};
  Mesh b = a;
  b.materials.clear();
  b.submeshes = {{b.material_index("leaves"), 0, 3}};
  Mesh c = a;
  c.append(b);
  c.append(a);
  EXPECT_EQ(c.vertex_count(), 9u);
  ASSERT_EQ(c.materials.size(), 2u);
  ASSERT_EQ(c.submeshes.size(), 3u);
  EXPECT_EQ(c.submeshes[1].material, 1u);
  EXPECT_EQ(c.submeshes[2].material, 0u);
  EXPECT_EQ(c.indices[8], 8u);
  EXPECT_NEAR(c.surface_area(), 1.5, 1e-6);
  EXPECT_NO_THROW(c.validate("c"));
  c.indices.push_back(99);
  EXPECT_THROW(c.validate("c"), InputError);
}

TEST(File, AtomicWriteLeavesNothingOnFailure) {
  const auto dir = test::temp_dir();
  const std::string path = (dir / "out.txt").string();
  write_file_atomically(path, [](std::ostream& o) { o << "first"; });
  EXPECT_THROW(write_file_atomically(path, [](std::ostream& o) {
                 o << "partial";
                 throw InputError("x", "boom");
               }),
               InputError);
  std::ifstream in(path);
  std::string text;
  in >> text;
  EXPECT_EQ(text, "first");
  int files = 0;
  for ([[maybe_unused]] const auto& e : std::filesystem::directory_iterator(dir)) ++files;
  EXPECT_EQ(files, 1);
  EXPECT_THROW(write_file_atomically((dir / "missing" / "x").string(), [](std::ostream&) {}), IoError);
  EXPECT_EQ(file_extension("a/b.PLY"), "ply");
  EXPECT_THROW(read_file_bytes((dir / "nope").string()), IoError);
}

TEST(Report, StagesAndMetrics) {
  Report r;
  { auto s = r.stage("read"); }
  r.add_seconds("read", 1.0);
  r.set("lod/0/triangles", 120);
  const auto j = r.to_json();
  EXPECT_EQ(j["metrics"]["lod"]["0"]["triangles"], 120);
  EXPECT_EQ(j["stages"].size(), 1u);
  EXPECT_GE(j["stages"][0]["seconds"].get<double>(), 1.0);
}

}  // namespace
}  // namespace treerecon
