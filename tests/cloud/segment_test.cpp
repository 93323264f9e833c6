// Plot segmentation (cloud/segment.h): synthetic stands of known membership on sloping ground
// (stems and crowns as point surfaces), scored with the targets in both modes; the
// score itself on hand-made labels; bad input; determinism; the shared TLS plot.
#include "treerecon/cloud/segment.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>

#include "test_util.h"
#include "treerecon/core/error.h"
#include "treerecon/io/point_cloud_io.h"

namespace treerecon {
namespace {

constexpr double kPi = std::numbers::pi;

struct Stand {
  PointCloud cloud;
  std::vector<std::int32_t> truth;  // 0 ground, else tree id
  std::vector<Eigen::Vector2d> positions;
  std::vector<double> dbh;
};

double ground_z(double x, double y) { return 0.09 * x - 0.04 * y + 0.25 * std::sin(0.3 * x) * std::cos(0.25 * y); }

// Trees on a grid with jitter: a stem (surface points every ~3 cm) up to the crown centre, and a
// crown of branch-like points in a ball whose radius reaches 0.95 x half the spacing, so
// neighbouring crowns nearly touch. Ground: a slope of ~5 degrees with 0.25 m relief.
// With `foliage`, each crown also has a leafy upper half-shell (what an airborne scan sees).
Stand make_stand(int per_side, double spacing, std::uint32_t seed, bool with_ground = true, bool foliage = false,
                 double crown_fraction = 0.95) {
  Stand s;
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  std::normal_distribution<double> g(0, 1);
  const double size = per_side * spacing;
  if (with_ground) {
    for (double x = 0; x < size; x += 0.12) {
      for (double y = 0; y < size; y += 0.12) {
        const double px = x + 0.1 * u(rng), py = y + 0.1 * u(rng);
        s.cloud.add_world({px, py, ground_z(px, py) + 0.005 * g(rng)});
        s.truth.push_back(0);
      }
    }
  }
  int id = 0;
  for (int j = 0; j < per_side; ++j) {
    for (int i = 0; i < per_side; ++i) {
      ++id;
      const Eigen::Vector2d p((i + 0.5) * spacing + 0.4 * (u(rng) - 0.5), (j + 0.5) * spacing + 0.4 * (u(rng) - 0.5));
      const double r = 0.08 + 0.08 * u(rng);
      const double z0 = ground_z(p.x(), p.y());
      const double height = 9 + 3 * u(rng), crown_r = crown_fraction * spacing / 2, crown_z = z0 + height - crown_r;
      s.positions.push_back(p);
      s.dbh.push_back(2 * r);
      const int stem_points = static_cast<int>(2 * kPi * r * (crown_z - z0) / (0.03 * 0.03));
      for (int k = 0; k < stem_points; ++k) {
        const double a = 2 * kPi * u(rng);
        s.cloud.add_world({p.x() + r * std::cos(a), p.y() + r * std::sin(a), z0 + (crown_z - z0) * u(rng)});
        s.truth.push_back(id);
      }
      // Crown: 40 straight branches from the stem top outwards, points every 5 cm.
      for (int b = 0; b < 40; ++b) {
        Eigen::Vector3d d(g(rng), g(rng), g(rng));
        d.normalize();
        const double len = crown_r * (0.7 + 0.3 * u(rng));
        for (double t = 0; t < len; t += 0.05) {
          s.cloud.add_world(Eigen::Vector3d(p.x(), p.y(), crown_z) + t * d + 0.01 * Eigen::Vector3d(g(rng), g(rng), g(rng)));
          s.truth.push_back(id);
        }
      }
      for (int k = 0; foliage && k < 1500; ++k) {
        Eigen::Vector3d d(g(rng), g(rng), std::abs(g(rng)));
        s.cloud.add_world(Eigen::Vector3d(p.x(), p.y(), crown_z) + crown_r * d.normalized());
        s.truth.push_back(id);
      }
    }
  }
  return s;
}

TEST(SegmentPlot, TerrestrialStandMeetsTheTargets) {
  const Stand s = make_stand(3, 4.0, 7);
  SegmentOptions o;
  o.mode = SegmentMode::Auto;
  const SegmentResult r = segment_plot(s.cloud, o, "stand");
  EXPECT_EQ(r.mode, SegmentMode::Tls);
  ASSERT_EQ(r.trees.size(), 9u);
  const SegmentScore score = score_segmentation(s.truth, r.labels);
  EXPECT_EQ(score.found, 9u);
  EXPECT_GE(score.min_point_share, 0.9);
  // Every tree is found at its stem, with its DBH from the circle fit.
  for (std::size_t t = 0; t < s.positions.size(); ++t) {
    double best = 1e9;
    const SegmentedTree* match = nullptr;
    for (const auto& tr : r.trees) {
      const double d = (tr.position - s.positions[t]).norm();
      if (d < best) best = d, match = &tr;
    }
    ASSERT_NE(match, nullptr);
    EXPECT_LT(best, 0.05) << "tree " << t;
    EXPECT_TRUE(match->stem);
    EXPECT_NEAR(match->dbh, s.dbh[t], 0.02) << "tree " << t;
    EXPECT_GT(match->height, 8.5);
  }
  // Ground points are ground (a few lie on the stems' feet within the band).
  std::size_t ground_ok = 0, ground = 0;
  for (std::size_t i = 0; i < s.truth.size(); ++i) {
    if (s.truth[i] == 0) ++ground, ground_ok += r.labels[i] < 0;
  }
  EXPECT_GT(static_cast<double>(ground_ok), 0.99 * static_cast<double>(ground));
}

TEST(SegmentPlot, AirborneModeFromCanopyTops) {
  // Crowns 1.2 m apart (leafy domes): the canopy's hole filling closes gaps up to ~2 cells, so
  // crowns that touch are the synthetic plots' case (bench/segment_score.sh).
  const Stand s = make_stand(3, 4.0, 11, true, true, 0.7);
  SegmentOptions o;
  o.mode = SegmentMode::Als;
  const SegmentResult r = segment_plot(s.cloud, o, "stand");
  EXPECT_EQ(r.mode, SegmentMode::Als);
  // Known shortfall (docs/segment.md): one pair of neighbouring domes is merged on this stand
  // (8 of 9 trees); the found trees keep their points.
  EXPECT_GE(r.trees.size(), 8u) << r.tops_found << " tops";
  EXPECT_LE(r.trees.size(), 9u);
  const SegmentScore score = score_segmentation(s.truth, r.labels);
  EXPECT_GE(score.found, 8u);
  EXPECT_GE(score.min_point_share, 0.9);
  for (const auto& t : r.trees) EXPECT_FALSE(t.stem);
}

// One crown that grows around a gap (an open-grown tree whose centre is empty from above): a ring
// of foliage 3 m from the centre with two tops on opposite sides, 0.8 m above the passes around the
// ring. The straight line between the tops crosses the empty centre (a 10 m dip), the ring itself
// does not: one tree (flood_crowns: the highest pass decides). Beside it, a second dome 3 m away,
// across a real gap: a tree of its own.
TEST(SegmentPlot, AirborneCrownAroundAGapIsOneTree) {
  PointCloud cloud;
  std::vector<std::int32_t> truth;
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(0, 1);
  for (double x = -6; x < 14; x += 0.25) {
    for (double y = -6; y < 6; y += 0.25) {
      const double px = x + 0.2 * u(rng), py = y + 0.2 * u(rng);
      const double rho = std::hypot(px, py), theta = std::atan2(py, px);
      const double dome = std::hypot(px - 9.5, py);
      if (rho > 2.3 && rho < 3.7) {
        cloud.add_world({px, py, 10 + 0.4 * std::cos(2 * theta) - 0.3 * std::abs(rho - 3)});
        truth.push_back(1);
      } else if (dome < 2.5) {
        cloud.add_world({px, py, 9 - 0.6 * dome * dome / 2.5});
        truth.push_back(2);
      }
      cloud.add_world({px, py, 0.01 * u(rng)});
      truth.push_back(0);
    }
  }
  SegmentOptions o;
  o.mode = SegmentMode::Als;
  const SegmentResult r = segment_plot(cloud, o, "ring");
  ASSERT_EQ(r.trees.size(), 2u) << r.tops_found << " tops";
  const SegmentScore score = score_segmentation(truth, r.labels);
  EXPECT_EQ(score.found, 2u);
  EXPECT_GE(score.min_point_share, 0.95);
}

TEST(SegmentPlot, Deterministic) {
  const Stand s = make_stand(2, 4.0, 3);
  SegmentOptions o;
  const SegmentResult a = segment_plot(s.cloud, o, "stand");
  const SegmentResult b = segment_plot(s.cloud, o, "stand");
  EXPECT_EQ(a.labels, b.labels);
  ASSERT_EQ(a.trees.size(), b.trees.size());
  for (std::size_t i = 0; i < a.trees.size(); ++i) {
    EXPECT_EQ(a.trees[i].position, b.trees[i].position);
    EXPECT_EQ(std::isnan(a.trees[i].dbh), std::isnan(b.trees[i].dbh));
    if (!std::isnan(a.trees[i].dbh)) {
      EXPECT_EQ(a.trees[i].dbh, b.trees[i].dbh);
    }
  }
}

TEST(SegmentPlot, OneTreeIsAPlot) {
  const Stand s = make_stand(1, 6.0, 5);
  const SegmentResult r = segment_plot(s.cloud, SegmentOptions{}, "one");
  ASSERT_EQ(r.trees.size(), 1u);
  const SegmentScore score = score_segmentation(s.truth, r.labels);
  EXPECT_EQ(score.found, 1u);
  EXPECT_GE(score.min_point_share, 0.95);
}

TEST(SegmentPlot, BadInput) {
  EXPECT_THROW(segment_plot(PointCloud{}, SegmentOptions{}, "empty"), InputError);
  // No ground: trees only.
  const Stand bare = make_stand(2, 4.0, 9, false);
  try {
    segment_plot(bare.cloud, SegmentOptions{}, "bare.ply");
    ADD_FAILURE() << "no error for a plot without ground";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("bare.ply"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("ground"), std::string::npos) << e.what();
  }
  // Ground only: no trees.
  Stand flat = make_stand(2, 4.0, 9);
  std::vector<bool> keep(flat.truth.size());
  for (std::size_t i = 0; i < keep.size(); ++i) keep[i] = flat.truth[i] == 0;
  flat.cloud.filter(keep);
  EXPECT_THROW(segment_plot(flat.cloud, SegmentOptions{}, "flat"), InputError);
  EXPECT_THROW(parse_segment_mode("lidar"), InputError);
}

TEST(SegmentScore, KnownAnswers) {
  // Truth: tree 1 has 4 points, tree 2 has 4, tree 3 has 2; ground 2.
  const std::vector<std::int32_t> truth = {1, 1, 1, 1, 2, 2, 2, 2, 3, 3, 0, 0};
  // Tree 1 intact (as 7); tree 2 split 3 + 1 (1 point into 7); tree 3 lost into 5 (1 of 2 < 50 %: shared with ground).
  const std::vector<std::int32_t> pred = {7, 7, 7, 7, 5, 5, 5, 7, 5, -1, -1, 5};
  const SegmentScore s = score_segmentation(truth, pred);
  EXPECT_EQ(s.true_trees, 3u);
  EXPECT_EQ(s.predicted_trees, 2u);
  // Pairs by shared points: (1,7)=4, (2,5)=3, (3,5)=1, (2,7)=1 -> 1 and 2 matched, 3 not (5 taken).
  EXPECT_EQ(s.found, 2u);
  EXPECT_DOUBLE_EQ(s.found_share, 2.0 / 3.0);
  ASSERT_EQ(s.point_share.size(), 3u);
  EXPECT_DOUBLE_EQ(s.point_share[0], 1.0);
  EXPECT_DOUBLE_EQ(s.point_share[1], 0.75);
  EXPECT_DOUBLE_EQ(s.point_share[2], 0.0);
  EXPECT_DOUBLE_EQ(s.min_point_share, 0.75);
  EXPECT_DOUBLE_EQ(s.mean_point_share, 0.875);
  EXPECT_THROW(score_segmentation(truth, {1, 2}), InputError);
}

TEST(SegmentPlot, SharedTerrestrialPlot) {
  const std::string path = test::shared_data("plots/treels_pine_plot.las");
  TREERECON_REQUIRE_SHARED(path);
  const PointCloud cloud = read_point_cloud(path);
  const SegmentResult r = segment_plot(cloud, SegmentOptions{}, path);
  EXPECT_EQ(r.mode, SegmentMode::Tls);
  // TreeLS's example plot: a 10 x 10 m clip of a pine stand (count checked by eye, docs/segment.md).
  EXPECT_GE(r.trees.size(), 8u);
  EXPECT_LE(r.trees.size(), 40u);
  std::size_t with_dbh = 0;
  for (const auto& t : r.trees) {
    if (!std::isnan(t.dbh)) {
      ++with_dbh;
      EXPECT_GT(t.dbh, 0.05);
      EXPECT_LT(t.dbh, 0.8);
    }
  }
  EXPECT_GE(with_dbh, r.trees.size() / 2);
  EXPECT_LT(static_cast<double>(r.unassigned_points), 0.05 * static_cast<double>(cloud.size()));
}

}  // namespace
}  // namespace treerecon
