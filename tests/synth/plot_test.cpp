// synth --plot (synth/plot.h): trees placed apart, every point labelled with the tree its ray
// hit, the same bytes for a seed, the files written and read back; then the CLI end to end:
// synth --plot, segment --truth, plot.csv and the score in the report.
#include "treerecon/synth/plot.h"

#include <gtest/gtest.h>

#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "test_util.h"
#include "treerecon/core/error.h"
#include "treerecon/core/file.h"
#include "treerecon/io/point_cloud_io.h"

namespace treerecon::synth {
namespace {

PlotSpec small_spec(PlotScanner scanner) {
  PlotSpec s;
  s.trees = 3;
  s.size = 10.0;
  s.seed = 4;
  s.max_cycles = 5;  // young trees: quick to grow in Debug
  s.height_min = 6.0;
  s.height_max = 8.0;
  s.scanner = scanner;
  s.stations = 2;
  s.angular_step_deg = 1.0;
  s.als_density = 10.0;
  return s;
}

TEST(SynthPlot, LabelsPlacementAndDeterminism) {
  const SynthPlot a = make_plot(small_spec(PlotScanner::Tls));
  ASSERT_EQ(a.trees.size(), 3u);
  ASSERT_EQ(a.tree.size(), a.cloud.size());
  std::size_t ground = 0;
  std::vector<std::size_t> per_tree(4, 0);
  for (auto id : a.tree) {
    ASSERT_GE(id, 0);
    ASSERT_LE(id, 3);
    if (id == 0) ++ground;
    else ++per_tree[static_cast<std::size_t>(id)];
  }
  EXPECT_GT(ground, a.cloud.size() / 10);
  for (const PlotTree& t : a.trees) {
    EXPECT_EQ(per_tree[static_cast<std::size_t>(t.id)], t.points);
    EXPECT_GT(t.points, 200u) << "tree " << t.id;
    EXPECT_GE(t.height, 5.5);
    EXPECT_GT(t.dbh, 0.05);
    // Inside the plot, crowns apart (at most the allowed overlap).
    EXPECT_GE(t.base.x(), 0.0);
    EXPECT_LE(t.base.x(), 10.0);
    for (const PlotTree& o : a.trees) {
      if (o.id != t.id) {
        EXPECT_GE((o.base - t.base).head<2>().norm(), 0.9 * (o.crown_radius + t.crown_radius) - 1e-9);
      }
    }
  }
  // Tree points lie near their own base horizontally, within the crown's reach.
  for (std::size_t i = 0; i < a.cloud.size(); ++i) {
    if (a.tree[i] == 0) continue;
    const PlotTree& t = a.trees[static_cast<std::size_t>(a.tree[i] - 1)];
    ASSERT_LT((a.cloud.world(i) - t.base).head<2>().norm(), t.crown_radius + 0.05);
  }
  const SynthPlot b = make_plot(small_spec(PlotScanner::Tls));
  EXPECT_EQ(a.cloud.positions(), b.cloud.positions());
  EXPECT_EQ(a.tree, b.tree);
}

TEST(SynthPlot, AirborneAndFiles) {
  const SynthPlot p = make_plot(small_spec(PlotScanner::Als));
  ASSERT_FALSE(p.cloud.empty());
  std::size_t trees = 0;
  for (auto id : p.tree) trees += id > 0;
  EXPECT_GT(trees, 100u);
  const auto dir = test::temp_dir();
  write_plot((dir / "a").string(), p);
  write_plot((dir / "b").string(), p);
  EXPECT_EQ(read_file_bytes((dir / "a" / "plot.ply").string()), read_file_bytes((dir / "b" / "plot.ply").string()));
  const PointCloud back = read_point_cloud((dir / "a" / "plot.ply").string());
  ASSERT_EQ(back.size(), p.cloud.size());
  EXPECT_EQ(read_tree_labels((dir / "a" / "plot.ply").string()), p.tree);
  std::ifstream csv(dir / "a" / "truth.csv");
  std::string line;
  std::getline(csv, line);
  EXPECT_EQ(line, "id,x,y,z,height,dbh,crown_radius,species,seed,points");
  int rows = 0;
  while (std::getline(csv, line)) ++rows;
  EXPECT_EQ(rows, 3);
  EXPECT_THROW(read_tree_labels(test::fixture("ply/cloud_ascii.ply")), Error);
}

TEST(SynthPlot, TooManyTreesForThePlot) {
  PlotSpec s = small_spec(PlotScanner::Tls);
  s.trees = 3;
  s.size = 1.0;
  EXPECT_THROW(make_plot(s), InputError);
}

TEST(SegmentCli, SynthPlotSegmentedAndScored) {
  const auto dir = test::temp_dir();
  const std::string synth = "synth --plot 3 --plot-size 10 --seed 4 --cycles 6 --height 7 --stations 2 --angular-step 1 -o " +
                            (dir / "synth").string() + " --quiet";
  const auto s = test::run_cli(synth);
  ASSERT_EQ(s.exit_code, 0) << s.err;
  const std::string plot = (dir / "synth" / "plot.ply").string();
  const auto r = test::run_cli("segment " + plot + " -o " + (dir / "trees").string() + " --truth " + plot + " --preview " +
                               (dir / "top.png").string() + " --report " + (dir / "r.json").string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::ifstream rj(dir / "r.json");
  const nlohmann::json report = nlohmann::json::parse(rj);
  const auto& m = report["metrics"];
  EXPECT_EQ(m["mode"], "tls");
  EXPECT_EQ(m["trees"], 3);
  EXPECT_EQ(m["score"]["found"], 3) << m.dump();
  EXPECT_GE(m["score"]["min_point_share"].get<double>(), 0.9) << m.dump();
  std::ifstream csv(dir / "trees" / "plot.csv");
  std::string line;
  std::getline(csv, line);
  EXPECT_EQ(line, "tree_id,file,x,y,z,height,dbh,crown_projection_area,points,found_by");
  int rows = 0;
  std::size_t points = 0;
  while (std::getline(csv, line)) {
    ++rows;
    std::vector<std::string> f;
    std::stringstream ls(line);
    for (std::string c; std::getline(ls, c, ',');) f.push_back(c);
    ASSERT_EQ(f.size(), 10u) << line;
    EXPECT_EQ(f[9], "stem");
    EXPECT_GT(std::stod(f[5]), 5.5);    // height
    EXPECT_GT(std::stod(f[6]), 0.05);   // dbh
    EXPECT_GT(std::stod(f[7]), 1.0);    // crown area
    const PointCloud tree = read_point_cloud((dir / "trees" / f[1]).string());
    EXPECT_EQ(tree.size(), std::stoul(f[8]));
    points += tree.size();
  }
  EXPECT_EQ(rows, 3);
  EXPECT_GT(points, 1000u);
  EXPECT_TRUE(std::filesystem::exists(dir / "top.png"));
  // Bad input: an empty cloud and a missing file give one-line errors, exit 1, no output folder.
  {
    std::ofstream e(dir / "empty.xyz");
  }
  const auto bad = test::run_cli("segment " + (dir / "empty.xyz").string() + " -o " + (dir / "none").string());
  EXPECT_EQ(bad.exit_code, 1);
  EXPECT_FALSE(std::filesystem::exists(dir / "none"));
}

}  // namespace
}  // namespace treerecon::synth
