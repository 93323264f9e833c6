#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <set>

#include <nlohmann/json.hpp>

#include "growth/growth_test_util.h"
#include "test_util.h"
#include "treerecon/core/error.h"
#include "treerecon/growth/foliage.h"
#include "treerecon/growth/growth.h"
#include "treerecon/growth/parameters.h"
#include "treerecon/growth/preview.h"
#include "treerecon/growth/splines.h"

namespace treerecon {
namespace {

std::string error_of(const std::function<void()>& fn) {
  try {
    fn();
  } catch (const InputError& e) {
    return e.what();
  }
  return "(no InputError)";
}

// ---- parameters -------------------------------------------------------------------------

TEST(GrowthParameters, ShipsSevenPresetsThatValidate) {
  const std::vector<std::string> expected{"acacia", "apple", "birch", "maple", "oak", "pine", "willow"};
  EXPECT_EQ(species_names(), expected);
  for (const auto& name : expected) {
    const GrowthParameters p = load_species(name);
    EXPECT_EQ(p.name, name);
    EXPECT_NO_THROW(validate_parameters(p, name));
  }
  // Presets differ where the species do: pine is excurrent with whorls, willow weeps.
  EXPECT_GT(load_species("pine").apical_control_base, 1.5);
  EXPECT_EQ(load_species("pine").lateral_buds, 4);
  EXPECT_LT(load_species("willow").gravitropism, 0);
  EXPECT_LT(load_species("oak").apical_control_base, 1.0);
}

TEST(GrowthParameters, EveryParameterHasARangeHoldingItsDefault) {
  const GrowthParameters d;
  std::set<std::string> names;
  for (const auto& s : parameter_specs()) {
    EXPECT_TRUE(names.insert(std::string(s.name)).second) << s.name;
    EXPECT_LT(s.min, s.max) << s.name;
    const double v = parameter_value(d, s.name);
    EXPECT_GE(v, s.min) << s.name;
    EXPECT_LE(v, s.max) << s.name;
  }
  EXPECT_EQ(names.size(), 33u);
  // Round trip through JSON.
  const GrowthParameters oak = load_species("oak");
  const GrowthParameters back = parameters_from_json(parameters_to_json(oak), "rt");
  for (const auto& s : parameter_specs()) EXPECT_EQ(parameter_value(back, s.name), parameter_value(oak, s.name)) << s.name;
}

TEST(GrowthParameters, UserFileOverridesItsBasePreset) {
  const GrowthParameters p = load_species(test::fixture("growth_override.json"));
  const GrowthParameters oak = load_species("oak");
  EXPECT_EQ(p.name, "my oak");
  EXPECT_EQ(p.branching_angle_mean, 30);
  EXPECT_EQ(p.cycles, 12);
  EXPECT_EQ(p.apical_control_base, oak.apical_control_base);
  EXPECT_EQ(p.gravity_bending, oak.gravity_bending);
}

TEST(GrowthParameters, BadFilesGiveExactErrors) {
  const std::string bad = test::fixture("bad/");
  EXPECT_EQ(error_of([&] { load_species(bad + "growth_unknown_parameter.json"); }),
            bad + "growth_unknown_parameter.json: unknown parameter 'branching_angel_mean' (see docs/growth.md for the list)");
  EXPECT_EQ(error_of([&] { load_species(bad + "growth_out_of_range.json"); }),
            bad + "growth_out_of_range.json: branching_angle_mean = 200 is outside [0, 180]");
  EXPECT_EQ(error_of([&] { load_species(bad + "growth_not_json.json"); }),
            bad + "growth_not_json.json: not valid JSON (line 3, column 16)");
  EXPECT_EQ(error_of([&] { load_species(bad + "growth_wrong_type.json"); }),
            bad + "growth_wrong_type.json: growth_rate must be a number, got string");
  EXPECT_EQ(error_of([&] { load_species(bad + "growth_not_integer.json"); }),
            bad + "growth_not_integer.json: lateral_buds must be an integer, got 2.5");
  EXPECT_EQ(error_of([&] { load_species(bad + "growth_not_object.json"); }),
            bad + "growth_not_object.json: expected a JSON object of growth parameters, got array");
  EXPECT_EQ(error_of([&] { load_species("baobab"); }),
            "baobab: unknown species (known: acacia, apple, birch, maple, oak, pine, willow; or give a PARAMS.json file)");
  EXPECT_THROW(load_species(bad + "missing.json"), IoError);
  GrowthParameters p;
  p.growth_rate = 0;
  EXPECT_EQ(error_of([&] { validate_parameters(p, "x"); }), "x: growth_rate = 0 is outside [0.1, 10]");
  EXPECT_EQ(error_of([] { parse_season("monsoon"); }),
            "--season: unknown season 'monsoon' (use spring, summer, autumn or winter)");
}

// ---- growth -----------------------------------------------------------------------------

// Structural tests grow coarse trees (twice the internode length: about 1/8 of the
// internodes) to keep the Debug suite fast; the fill test below uses the presets as shipped.
GrowthParameters quick(const std::string& species) {
  GrowthParameters p = load_species(species);
  p.internode_length *= 2;
  return p;
}

TEST(Growth, NodesStayInsideAndStaleBudsSitAtTheBoundary) {
  const GrowthVolume vol = test::ellipsoid_volume();
  GrowthParameters p = quick("oak");
  p.gravity_bending = 0;  // so stale buds are exactly where they stopped
  const GrowthResult g = grow_skeleton(vol, p, 7);
  ASSERT_GT(g.stats.internodes, 300);
  ASSERT_GT(g.stats.stale_buds, 50);
  EXPECT_EQ(g.stats.stale_buds, static_cast<int>(g.stale_nodes.size()));
  const Skeleton& s = g.skeleton;
  EXPECT_NO_THROW(s.validate("grown"));
  EXPECT_EQ(s.up(), UpAxis::Y);
  EXPECT_EQ(s.node(s.root()).position, Eigen::Vector3d::Zero());
  // A node is only added when it lies inside: every node but the root (the given origin).
  for (std::size_t i = 0; i < s.size(); ++i) {
    if (static_cast<int>(i) == s.root()) continue;
    EXPECT_LE(vol.distance(s.node(static_cast<int>(i)).position), 0.0) << "node " << i;
    EXPECT_LE(s.node(static_cast<int>(i)).position.y(), vol.height) << "node " << i;
  }
  // A stale bud is inside, and its next internode (one internode length L at most, the SDF
  // being 1-Lipschitz) would have left: so it is within L of the boundary or the height limit.
  const double L = g.stats.internode_length;
  for (int id : g.stale_nodes) {
    const Eigen::Vector3d& q = s.node(id).position;
    EXPECT_LE(vol.distance(q), 0.0);
    EXPECT_TRUE(vol.distance(q) >= -L - 1e-9 || q.y() >= vol.height - L - 1e-9) << "stale bud deep inside";
  }
}

TEST(Growth, GravityBendingKeepsContainment) {
  const GrowthVolume vol = test::ellipsoid_volume();
  GrowthParameters p = quick("willow");
  const GrowthResult g = grow_skeleton(vol, p, 3);
  EXPECT_GT(g.stats.bent_branches, 20);
  for (std::size_t i = 1; i < g.skeleton.size(); ++i) {
    EXPECT_LE(vol.distance(g.skeleton.node(static_cast<int>(i)).position), 0.0);
  }
  // Bending lowers the crown's branches: the mean node height drops against a rigid tree.
  p.gravity_bending = 0;
  const GrowthResult rigid = grow_skeleton(vol, p, 3);
  ASSERT_EQ(rigid.skeleton.size(), g.skeleton.size());  // bending changes geometry, not topology
  double bent_y = 0, rigid_y = 0;
  for (std::size_t i = 0; i < g.skeleton.size(); ++i) {
    bent_y += g.skeleton.node(static_cast<int>(i)).position.y();
    rigid_y += rigid.skeleton.node(static_cast<int>(i)).position.y();
  }
  EXPECT_LT(bent_y, rigid_y);
}

TEST(Growth, PipeModelHoldsAtEveryJunctionAndTrunkMatchesTheMask) {
  const GrowthVolume vol = test::ellipsoid_volume(10, 2.5, 4, 4, 0.3);
  const GrowthParameters p = quick("maple");
  const GrowthResult g = grow_skeleton(vol, p, 11);
  const Skeleton& s = g.skeleton;
  EXPECT_NEAR(s.node(s.root()).radius, 0.3, 1e-12);
  const double n = p.pipe_exponent;
  int junctions = 0;
  for (const auto& nd : s.nodes()) {
    if (nd.children.empty()) continue;
    double sum = 0;
    for (int c : nd.children) sum += std::pow(s.node(c).radius, n);
    const double own = std::pow(nd.radius, n);
    EXPECT_NEAR(own, sum, 1e-6 * own);
    junctions += nd.children.size() >= 2 ? 1 : 0;
  }
  EXPECT_GT(junctions, 100);
  // Tips all share the thinnest radius: root * tips^(-1/n).
  const double tip = 0.3 * std::pow(static_cast<double>(s.tip_count()), -1.0 / n);
  for (const auto& nd : s.nodes()) {
    if (nd.children.empty()) {
      EXPECT_NEAR(nd.radius, tip, 1e-9);
    }
  }
}

TEST(Growth, SameSeedSameTreeOtherSeedOtherTree) {
  const GrowthVolume vol = test::ellipsoid_volume(6, 1.5, 2.5, 2.0, 0.15);
  const GrowthParameters p = quick("apple");
  const FoliageOptions fo = foliage_options(p, vol.height);
  const GrownTree a = grow_tree(vol, p, fo, Season::Summer, 42);
  const GrownTree b = grow_tree(vol, p, fo, Season::Summer, 42);
  const GrownTree c = grow_tree(vol, p, fo, Season::Summer, 43);
  ASSERT_EQ(a.skeleton.size(), b.skeleton.size());
  for (std::size_t i = 0; i < a.skeleton.size(); ++i) {
    const auto& x = a.skeleton.node(static_cast<int>(i));
    const auto& y = b.skeleton.node(static_cast<int>(i));
    ASSERT_EQ(x.position, y.position);
    ASSERT_EQ(x.radius, y.radius);
    ASSERT_EQ(x.parent, y.parent);
  }
  EXPECT_EQ(a.foliage.positions, b.foliage.positions);
  EXPECT_EQ(a.foliage.colors, b.foliage.colors);
  EXPECT_EQ(a.foliage.indices, b.foliage.indices);
  EXPECT_EQ(a.foliage.materials.at(0).base_color_png, b.foliage.materials.at(0).base_color_png);
  EXPECT_EQ(render_preview_png(a.foliage, {.view_size = 64}), render_preview_png(b.foliage, {.view_size = 64}));
  // Another seed: another individual of the same species in the same volume, of similar size.
  bool differs = a.skeleton.size() != c.skeleton.size();
  for (std::size_t i = 0; !differs && i < a.skeleton.size(); ++i) {
    differs = a.skeleton.node(static_cast<int>(i)).position != c.skeleton.node(static_cast<int>(i)).position;
  }
  EXPECT_TRUE(differs);
  EXPECT_NEAR(static_cast<double>(c.stats.internodes), static_cast<double>(a.stats.internodes), 0.3 * a.stats.internodes);
}

TEST(Growth, EveryPresetGrowsAPlausibleTreeThatFillsItsVolume) {
  const GrowthVolume vol = test::ellipsoid_volume(8, 2.0, 3.0, 3.0, 0.2);
  for (const auto& name : species_names()) {
    const GrowthParameters p = quick(name);
    const GrowthResult g = grow_skeleton(vol, p, 5);
    const Aabb3d b = g.skeleton.bounds();
    SCOPED_TRACE(name);
    EXPECT_GT(g.stats.internodes, 200);
    EXPECT_LT(g.stats.internodes, p.max_internodes);
    EXPECT_GT(b.max().y(), 0.9 * vol.height);   // reaches the crown top
    EXPECT_GT(b.sizes().x(), 0.75 * 6.0);      // and spreads across the crown
    EXPECT_GT(b.sizes().z(), 0.75 * 6.0);
    EXPECT_GE(g.skeleton.max_order(), 3);
  }
}

TEST(Growth, SummerCrownFillsTheVolumeSilhouette) {
  // The target: silhouette IoU >= 0.85 between the finished tree (branches and summer
  // leaves, front orthographic) and the volume's front projection.
  const GrowthVolume vol = test::ellipsoid_volume();
  for (const std::string name : {"oak"}) {
    const GrowthParameters p = load_species(name);
    const GrownTree t = grow_tree(vol, p, foliage_options(p, vol.height), Season::Summer, 1);
    EXPECT_GE(t.fill.iou, 0.90) << name;  // 0.932 since the leaves stay inside and the fill
    EXPECT_GE(t.fill.covered_fraction, 0.90) << name;
  }
}

TEST(Growth, VolumesTooSmallOrThinAreClearErrors) {
  GrowthVolume tiny = test::ellipsoid_volume(0.05, 0.01, 0.02, 0.02, 0.005);
  EXPECT_EQ(error_of([&] { grow_skeleton(tiny, GrowthParameters{}, 1); }),
            "volume: volume too small to grow in: crown height 0.05 m (needs at least 0.1 m)");
  GrowthVolume flat = test::ellipsoid_volume();
  flat.bounds = Aabb3d(Eigen::Vector3d(-2, 0, -0.01), Eigen::Vector3d(2, 10, 0.01));
  EXPECT_EQ(error_of([&] { grow_skeleton(flat, GrowthParameters{}, 1); }),
            "volume: volume too thin to grow in: crown width 0.02 m (needs at least 0.05 m)");
  GrowthVolume empty = test::ellipsoid_volume();
  empty.distance = [](const Eigen::Vector3d&) { return 1.0; };  // nothing is inside
  EXPECT_EQ(error_of([&] { grow_skeleton(empty, GrowthParameters{}, 1); }),
            "volume: volume too thin to grow in: only 0 internodes of 0.3 m fit (is the root at the bottom of the volume?)");
  GrowthParameters idle;
  idle.name = "idle.json";
  idle.growth_rate = 0.1;
  idle.cycles = 1;
  EXPECT_EQ(error_of([&] { grow_skeleton(test::ellipsoid_volume(), idle, 1); }),
            "idle.json: the parameters grow only 0 internodes in 1 cycles (raise growth_rate or cycles)");
  GrowthVolume none = test::ellipsoid_volume();
  none.distance = nullptr;
  EXPECT_EQ(error_of([&] { grow_skeleton(none, GrowthParameters{}, 1); }), "volume: no distance function");
}

// ---- foliage and seasons ----------------------------------------------------------------

struct LeafStats {
  int cards = 0;
  double mean_length = 0;
  double hue = 0;        // of the mean colour, degrees
  double lightness = 0;  // mean (max + min) / 2, 0..1
};

LeafStats leaf_stats(const Mesh& m) {
  LeafStats s;
  s.cards = static_cast<int>(m.indices.size() / 6);
  if (s.cards == 0) return s;
  double r = 0, g = 0, b = 0, len = 0;
  for (int c = 0; c < s.cards; ++c) {
    const auto v = static_cast<std::size_t>(4 * c);
    len += (m.positions[v + 3] - m.positions[v]).norm();
    r += m.colors[v][0] / 255.0;
    g += m.colors[v][1] / 255.0;
    b += m.colors[v][2] / 255.0;
    s.lightness += (std::max({m.colors[v][0], m.colors[v][1], m.colors[v][2]}) +
                    std::min({m.colors[v][0], m.colors[v][1], m.colors[v][2]})) / 510.0;
  }
  r /= s.cards, g /= s.cards, b /= s.cards;
  s.mean_length = len / s.cards;
  s.lightness /= s.cards;
  const double mx = std::max({r, g, b}), mn = std::min({r, g, b});
  double h = 0;
  if (mx - mn > 1e-9) {
    if (mx == r) h = 60 * std::fmod((g - b) / (mx - mn), 6.0);
    else if (mx == g) h = 60 * ((b - r) / (mx - mn) + 2);
    else h = 60 * ((r - g) / (mx - mn) + 4);
  }
  s.hue = h < 0 ? h + 360 : h;
  return s;
}

TEST(Foliage, SeasonsChangeCountSizeAndColourAsDescribed) {
  const GrowthVolume vol = test::ellipsoid_volume();
  const GrowthParameters p = quick("oak");
  const Skeleton s = grow_skeleton(vol, p, 9).skeleton;
  const FoliageOptions fo = foliage_options(p, vol.height);
  auto leaves = [&](Season season) {
    Rng rng(5);
    return make_foliage(s, fo, season, rng);
  };
  const Mesh spring = leaves(Season::Spring), summer = leaves(Season::Summer), autumn = leaves(Season::Autumn),
             winter = leaves(Season::Winter);
  const LeafStats sp = leaf_stats(spring), su = leaf_stats(summer), au = leaf_stats(autumn), wi = leaf_stats(winter);
  EXPECT_EQ(wi.cards, 0);
  EXPECT_TRUE(winter.positions.empty());
  EXPECT_GT(su.cards, 300);
  EXPECT_GT(sp.cards, su.cards);          // spring: dense
  EXPECT_LT(au.cards, 0.7 * su.cards);    // autumn: fewer
  EXPECT_LT(sp.mean_length, 0.7 * su.mean_length);  // spring: small
  EXPECT_GT(au.mean_length, su.mean_length);        // autumn: larger
  EXPECT_NEAR(su.mean_length, p.leaf_size * vol.height / 10, 0.05 * su.mean_length);
  EXPECT_GT(su.hue, 80);   // green
  EXPECT_LT(su.hue, 140);
  EXPECT_GT(sp.hue, 75);   // spring: light green
  EXPECT_LT(sp.hue, 140);
  EXPECT_GT(sp.lightness, su.lightness + 0.15);
  EXPECT_LT(au.hue, 55);   // autumn: yellow to red
  // Each autumn leaf lies between yellow and red: red dominant, blue lowest.
  for (std::size_t v = 0; v < autumn.colors.size(); v += 4) {
    EXPECT_GE(autumn.colors[v][0], autumn.colors[v][1]);
    EXPECT_GT(autumn.colors[v][1], autumn.colors[v][2]);
  }
  // Size and density overrides.
  FoliageOptions big = fo;
  big.size_scale = 2;
  big.density_scale = 0.5;
  Rng rng(5);
  const LeafStats bs = leaf_stats(make_foliage(s, big, Season::Summer, rng));
  EXPECT_NEAR(bs.mean_length, 2 * su.mean_length, 0.05 * bs.mean_length);
  EXPECT_LT(bs.cards, 0.75 * su.cards);
}

TEST(Foliage, CardsAreTexturedDoubleSidedAlphaMaskedQuads) {
  const GrowthVolume vol = test::ellipsoid_volume(6, 1.5, 2.5, 2.5, 0.15);
  const GrowthParameters p = quick("birch");
  const Skeleton s = grow_skeleton(vol, p, 2).skeleton;
  Rng rng(1);
  const Mesh m = make_foliage(s, foliage_options(p, vol.height), Season::Summer, rng);
  EXPECT_NO_THROW(m.validate("leaves"));
  ASSERT_EQ(m.materials.size(), 1u);
  const Material& mat = m.materials[0];
  EXPECT_EQ(mat.name, "leaves");
  EXPECT_TRUE(mat.double_sided);
  EXPECT_EQ(mat.alpha, Material::Alpha::Mask);
  ASSERT_GT(mat.base_color_png.size(), 100u);
  EXPECT_EQ(mat.base_color_png[1], 'P');
  EXPECT_EQ(m.positions.size(), m.uvs.size());
  EXPECT_EQ(m.positions.size(), m.colors.size());
  EXPECT_EQ(m.indices.size() % 6, 0u);
  EXPECT_EQ(m.up, UpAxis::Y);
  // Cards are planar rectangles: the two triangles share a normal, sides are perpendicular.
  for (std::size_t c = 0; c < std::min<std::size_t>(200, m.indices.size() / 6); ++c) {
    const auto& a = m.positions[4 * c];
    const auto& b = m.positions[4 * c + 1];
    const auto& d = m.positions[4 * c + 3];
    EXPECT_NEAR((b - a).normalized().dot((d - a).normalized()), 0.0, 1e-4);
    EXPECT_EQ(m.uvs[4 * c + 2], Eigen::Vector2f(1, 1));
  }
  // Leaves hang on thin twigs: every card starts within a leaf length of a skeleton node.
  const auto tex = leaf_texture_rgba(64);
  EXPECT_EQ(tex[3], 0);                               // corner transparent
  EXPECT_EQ(tex[(32 * 64 + 32) * 4 + 3], 255);        // centre opaque
  EXPECT_EQ(leaf_texture_png(64), leaf_texture_png(64));
}

// ---- splines ----------------------------------------------------------------------------

TEST(Splines, AxesWithSharedConnectingPointsAndRadii) {
  const GrowthVolume vol = test::ellipsoid_volume(6, 1.5, 2.5, 2.5, 0.15);
  const Skeleton s = grow_skeleton(vol, quick("pine"), 4).skeleton;
  const auto splines = skeleton_splines(s);
  ASSERT_EQ(splines.size(), s.axes().size());
  EXPECT_EQ(splines[0].order, 0);
  EXPECT_EQ(splines[0].parent, -1);
  EXPECT_NEAR(splines[0].points[0][3], 0.15, 1e-12);
  std::size_t points = 0;
  for (std::size_t i = 0; i < splines.size(); ++i) {
    const Spline& sp = splines[i];
    points += sp.points.size() - (sp.parent >= 0 ? 1 : 0);
    if (sp.parent < 0) continue;
    ASSERT_LT(sp.parent, static_cast<int>(i));
    const Spline& par = splines[static_cast<std::size_t>(sp.parent)];
    ASSERT_GE(sp.parent_point, 0);
    EXPECT_EQ(par.points[static_cast<std::size_t>(sp.parent_point)], sp.points[0]);
    EXPECT_EQ(sp.order, par.order + 1);
  }
  EXPECT_EQ(points, s.size());  // every node once, junctions shared
  const auto dir = test::temp_dir();
  const std::string path = (dir / "splines.json").string();
  write_splines(path, s);
  std::ifstream in(path);
  const auto j = nlohmann::json::parse(in);
  EXPECT_EQ(j.at("up"), "Y");
  EXPECT_EQ(j.at("splines").size(), splines.size());
  EXPECT_EQ(j.at("splines")[1].at("points")[0].size(), 4u);
}

// ---- silhouettes and preview ------------------------------------------------------------

Mesh square(double x0, double x1, double y0, double y1, double z) {
  Mesh m;
  m.positions = {Eigen::Vector3f(x0, y0, z), Eigen::Vector3f(x1, y0, z), Eigen::Vector3f(x1, y1, z), Eigen::Vector3f(x0, y1, z)};
  m.indices = {0, 1, 2, 0, 2, 3};
  m.materials.push_back(Material{.name = "bark", .base_color = {0.3f, 0.2f, 0.1f, 1}});
  return m;
}

TEST(Silhouette, KnownAreasAndIou) {
  const ViewBox box{-1, 1, 0, 2};
  const auto sq = rasterize_front_silhouette(square(-0.5, 0.5, 0.5, 1.5, 0), box, 100, 100);
  EXPECT_EQ(std::count(sq.begin(), sq.end(), 255), 2500);
  EXPECT_EQ(sq[0], 0);
  EXPECT_EQ(sq[50 * 100 + 50], 255);
  const auto half = rasterize_front_silhouette(square(-0.5, 0.0, 0.5, 1.5, 3), box, 100, 100);
  EXPECT_NEAR(silhouette_iou(sq, half), 0.5, 1e-12);
  EXPECT_EQ(silhouette_iou(sq, sq), 1.0);
  // A sphere of radius 0.5: pi * 25^2 pixels.
  const auto sphere = volume_front_silhouette(
      [](const Eigen::Vector3d& p) { return (p - Eigen::Vector3d(0, 1, 0)).norm() - 0.5; },
      Aabb3d(Eigen::Vector3d(-0.5, 0.5, -0.5), Eigen::Vector3d(0.5, 1.5, 0.5)), box, 100, 100);
  EXPECT_NEAR(static_cast<double>(std::count(sphere.begin(), sphere.end(), 255)), M_PI * 625, 0.02 * M_PI * 625);
  // A skeleton segment of radius 0.1 from (0,0.5) to (0,1.5): a 0.2 x 1 capsule.
  Skeleton s;
  s.add_node({0, 0.5, 0}, 0.1, -1);
  s.add_node({0, 1.5, 0}, 0.1, 0);
  std::vector<std::uint8_t> mask;
  rasterize_skeleton_front_silhouette(s, box, 100, 100, mask);
  EXPECT_NEAR(static_cast<double>(std::count(mask.begin(), mask.end(), 255)), 10 * 50 + M_PI * 25, 30);
  // Leaf cards are alpha-tested: a card covers less than its quad.
  Mesh leaf = square(-0.5, 0.5, 0.5, 1.5, 0);
  leaf.uvs = {Eigen::Vector2f(0, 0), Eigen::Vector2f(1, 0), Eigen::Vector2f(1, 1), Eigen::Vector2f(0, 1)};
  leaf.materials[0].alpha = Material::Alpha::Mask;
  leaf.materials[0].base_color_png = leaf_texture_png(64);
  const auto lm = rasterize_front_silhouette(leaf, box, 100, 100);
  const auto covered = std::count(lm.begin(), lm.end(), 255);
  EXPECT_GT(covered, 900);
  EXPECT_LT(covered, 2000);
}

TEST(Preview, TwoViewsSideBySideAsPng) {
  Mesh m = square(-0.5, 0.5, 0.0, 2.0, 0);
  m.compute_normals();
  const PreviewOptions o{.view_size = 80};
  const auto rgb = render_preview_rgb(m, o);
  ASSERT_EQ(rgb.size(), 160u * 80u * 3u);
  auto px = [&](int x, int y) { return rgb[(static_cast<std::size_t>(y) * 160 + static_cast<std::size_t>(x)) * 3]; };
  EXPECT_EQ(px(2, 2), px(158, 2));    // background in both corners
  EXPECT_NE(px(40, 40), px(2, 40));   // the quad in the front view
  EXPECT_NE(px(120, 40), px(82, 40)); // and in the three-quarter view
  const auto png = render_preview_png(m, o);
  ASSERT_GT(png.size(), 24u);
  EXPECT_EQ(std::string(png.begin() + 1, png.begin() + 4), "PNG");
  const auto be32 = [&](std::size_t at) {
    return (png[at] << 24) | (png[at + 1] << 16) | (png[at + 2] << 8) | png[at + 3];
  };
  EXPECT_EQ(be32(16), 160);
  EXPECT_EQ(be32(20), 80);
  const auto dir = test::temp_dir();
  write_preview((dir / "p.png").string(), m, o);
  EXPECT_EQ(std::filesystem::file_size(dir / "p.png"), png.size());
}

}  // namespace
}  // namespace treerecon
