#pragma once
// Leaf cards: double-sided, alpha-masked quads with UVs on a small leaf texture the project
// draws itself, placed along the thin branches and at their ends. Seasons change count, size
// and colour: spring small, light green, dense; summer full and green; autumn fewer, larger,
// yellow to red; winter bare.
#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "treerecon/core/mesh.h"
#include "treerecon/core/random.h"
#include "treerecon/core/skeleton.h"
#include "treerecon/growth/parameters.h"

namespace treerecon {

enum class Season : std::uint8_t { Spring, Summer, Autumn, Winter };

// "spring" | "summer" | "autumn" | "winter" (also "fall"); throws InputError("--season", ...).
Season parse_season(const std::string& name);
std::string season_name(Season s);

struct FoliageOptions {
  double leaf_size = 0.35;          // card length (m) for a 10 m tree, summer
  double leaf_aspect = 1.6;         // length / width
  double leaves_per_internode = 2;  // mean cards per leaf-bearing internode, summer
  int foliage_tip_count = 12;       // internodes carrying at most this many tips bear leaves
  double tree_height = 10.0;        // sizes scale by tree_height / 10
  double density_scale = 1.0;       // user override (--leaf-density), multiplies the season's
  double size_scale = 1.0;          // user override (--leaf-size), multiplies the season's
  // When set (the bounding volume's SDF, < 0 inside, Lipschitz <= 1), leaf cards are kept inside
  // the volume: a card whose tip pokes out is turned into the boundary's tangent plane at its tip,
  // then shrunk about its base while a corner stays outside, so the crown's silhouette ends where
  // the volume's does. Draws no random numbers (the same leaves, only moved).
  std::function<double(const Eigen::Vector3d&)> clip_distance;
};

// Foliage options from a species' parameters and the tree height (metres).
FoliageOptions foliage_options(const GrowthParameters& p, double tree_height);

// How a season scales the summer foliage, and its colour range (sRGB 0..255).
struct SeasonLook {
  double density = 1.0;
  double size = 1.0;
  Rgb8 color_a{};  // per-leaf colour is drawn between a and b
  Rgb8 color_b{};
};
SeasonLook season_look(Season s);

// A card's colour: between the season's two colours at t (0..1), times shade; opaque.
Rgba8 leaf_color(const SeasonLook& look, double t, double shade);
// Appends one leaf card: the quad base -/+ half, tip +/- half (UV v from the stem 0 to the tip
// 1), one normal and colour for its four vertices.
void append_leaf_card(Mesh& mesh, const Eigen::Vector3d& base, const Eigen::Vector3d& tip, const Eigen::Vector3d& half,
                      const Eigen::Vector3d& normal, const Rgba8& color);

// The leaf cards' material: "leaves", double-sided, alpha mask, leaf_texture_png(128), white base
// colour (the vertex colours tint it).
Material leaf_material();

// Leaf cards for a skeleton (Y up). Material "leaves" (double-sided, alpha mask, texture from
// leaf_texture_png()), per-vertex colours, UVs (u across, v from stem 0 to tip 1), normals.
// Winter returns an empty mesh (no materials). Deterministic in `rng`.
Mesh make_foliage(const Skeleton& skeleton, const FoliageOptions& options, Season season, Rng& rng);

// The leaf texture: size x size RGBA, a pointed leaf with a midrib and veins, near-white so the
// vertex colours tint it, alpha 0 outside. Deterministic.
std::vector<std::uint8_t> leaf_texture_rgba(int size = 128);
std::vector<std::uint8_t> leaf_texture_png(int size = 128);

}  // namespace treerecon
