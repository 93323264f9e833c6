#include "treerecon/growth/foliage.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "treerecon/core/png.h"
#include "treerecon/core/error.h"

namespace treerecon {

namespace {

const Eigen::Vector3d kUp(0, 1, 0);

Eigen::Vector3d any_perpendicular(const Eigen::Vector3d& v) {
  const Eigen::Vector3d a = std::abs(v.x()) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitZ();
  return v.cross(a).normalized();
}

std::uint8_t lerp8(std::uint8_t a, std::uint8_t b, double t) {
  return static_cast<std::uint8_t>(std::clamp(std::lround(a + (b - a) * t), 0L, 255L));
}

}  // namespace

Season parse_season(const std::string& name) {
  if (name == "spring") return Season::Spring;
  if (name == "summer") return Season::Summer;
  if (name == "autumn" || name == "fall") return Season::Autumn;
  if (name == "winter") return Season::Winter;
  throw InputError("--season", "unknown season '" + name + "' (use spring, summer, autumn or winter)");
}

std::string season_name(Season s) {
  switch (s) {
    case Season::Spring: return "spring";
    case Season::Summer: return "summer";
    case Season::Autumn: return "autumn";
    case Season::Winter: return "winter";
  }
  return "summer";
}

SeasonLook season_look(Season s) {
  switch (s) {
    case Season::Spring: return {1.4, 0.6, {150, 205, 80}, {190, 230, 120}};   // small, light green, dense
    case Season::Summer: return {1.0, 1.0, {52, 110, 36}, {88, 150, 52}};      // full, green
    case Season::Autumn: return {0.55, 1.15, {235, 196, 48}, {196, 52, 28}};   // fewer, larger, yellow..red
    case Season::Winter: return {0.0, 0.0, {0, 0, 0}, {0, 0, 0}};              // bare
  }
  return {};
}

FoliageOptions foliage_options(const GrowthParameters& p, double tree_height) {
  FoliageOptions o;
  o.leaf_size = p.leaf_size;
  o.leaf_aspect = p.leaf_aspect;
  o.leaves_per_internode = p.leaves_per_internode;
  o.foliage_tip_count = p.foliage_tip_count;
  o.tree_height = tree_height;
  return o;
}

std::vector<std::uint8_t> leaf_texture_rgba(int size) {
  size = std::clamp(size, 8, 2048);
  std::vector<std::uint8_t> img(static_cast<std::size_t>(size) * static_cast<std::size_t>(size) * 4);
  const std::array<double, 3> blade{228, 234, 216}, rib{168, 178, 156}, vein{196, 204, 186};
  for (int y = 0; y < size; ++y) {
    for (int x = 0; x < size; ++x) {
      const double u = (x + 0.5) / size - 0.5;   // across, 0 at the midrib
      const double v = (y + 0.5) / size;         // 0 at the stem (top row), 1 at the tip
      const double au = std::abs(u);
      bool inside = false;
      std::array<double, 3> c = blade;
      constexpr double kStem = 0.12;
      if (v < kStem) {
        inside = au < 0.018;  // petiole
        c = rib;
      } else {
        const double t = (v - kStem) / (1.0 - kStem - 0.02);  // 0 base .. 1 tip of the blade
        if (t <= 1.0) {
          // Rounded base, widest at about 40 %, pointed tip.
          const double half = 0.46 * std::pow(std::sin(std::numbers::pi * std::pow(t, 0.8)), 0.85);
          inside = au < half;
          if (inside) {
            const double edge = au / std::max(half, 1e-6);
            // Lateral veins run from the midrib toward the tip and the margin.
            const double phase = t * 7.0 - au * 5.0;
            const double f = phase - std::floor(phase);
            if (au < 0.014) {
              c = rib;
            } else if (std::min(f, 1.0 - f) < 0.06 && edge < 0.9) {
              c = vein;
            }
            const double shade = 1.0 - 0.12 * edge * edge;
            for (auto& ch : c) ch *= shade;
          }
        }
      }
      const std::size_t i = (static_cast<std::size_t>(y) * static_cast<std::size_t>(size) + static_cast<std::size_t>(x)) * 4;
      for (int k = 0; k < 3; ++k) img[i + static_cast<std::size_t>(k)] = static_cast<std::uint8_t>(std::lround(inside ? c[static_cast<std::size_t>(k)] : blade[static_cast<std::size_t>(k)]));
      img[i + 3] = inside ? 255 : 0;
    }
  }
  return img;
}

std::vector<std::uint8_t> leaf_texture_png(int size) {
  size = std::clamp(size, 8, 2048);
  const auto rgba = leaf_texture_rgba(size);
  return png::encode(rgba.data(), size, size, 4);
}

Rgba8 leaf_color(const SeasonLook& look, double t, double shade) {
  Rgba8 col{};
  for (std::size_t k = 0; k < 3; ++k) {
    col[k] = static_cast<std::uint8_t>(std::clamp(std::lround(lerp8(look.color_a[k], look.color_b[k], t) * shade), 0L, 255L));
  }
  col[3] = 255;
  return col;
}

void append_leaf_card(Mesh& mesh, const Eigen::Vector3d& base, const Eigen::Vector3d& tip, const Eigen::Vector3d& half,
                      const Eigen::Vector3d& normal, const Rgba8& color) {
  const auto b = static_cast<std::uint32_t>(mesh.positions.size());
  for (const Eigen::Vector3d& p : {Eigen::Vector3d(base - half), Eigen::Vector3d(base + half),
                                   Eigen::Vector3d(tip + half), Eigen::Vector3d(tip - half)}) {
    mesh.positions.push_back(p.cast<float>());
    mesh.normals.push_back(normal.cast<float>());
    mesh.colors.push_back(color);
  }
  mesh.uvs.insert(mesh.uvs.end(), {Eigen::Vector2f(0, 0), Eigen::Vector2f(1, 0), Eigen::Vector2f(1, 1),
                                   Eigen::Vector2f(0, 1)});
  mesh.indices.insert(mesh.indices.end(), {b, b + 1, b + 2, b, b + 2, b + 3});
}

Material leaf_material() {
  Material m;
  m.name = "leaves";
  m.base_color = {1, 1, 1, 1};
  m.roughness = 0.7f;
  m.double_sided = true;
  m.alpha = Material::Alpha::Mask;
  m.alpha_cutoff = 0.5f;
  m.base_color_png = leaf_texture_png(128);
  return m;
}

Mesh make_foliage(const Skeleton& skeleton, const FoliageOptions& o, Season season, Rng& rng) {
  Mesh mesh;
  mesh.name = "leaves";
  mesh.up = UpAxis::Y;
  const SeasonLook look = season_look(season);
  if (season == Season::Winter || skeleton.size() < 2) return mesh;
  const double density = o.leaves_per_internode * look.density * std::max(0.0, o.density_scale);
  const double length = o.leaf_size * (o.tree_height / 10.0) * look.size * std::max(0.0, o.size_scale);
  if (density <= 0 || length <= 0) return mesh;

  // Tips carried by each node's subtree: the thin, leaf-bearing twigs carry few.
  const std::vector<int> pre = skeleton.preorder();
  std::vector<int> tips(skeleton.size(), 0);
  for (auto it = pre.rbegin(); it != pre.rend(); ++it) {
    const auto& nd = skeleton.node(*it);
    int t = nd.children.empty() ? 1 : 0;
    for (int c : nd.children) t += tips[static_cast<std::size_t>(c)];
    tips[static_cast<std::size_t>(*it)] = t;
  }

  mesh.materials.push_back(leaf_material());

  const bool clip = static_cast<bool>(o.clip_distance);
  auto outside = [&](const Eigen::Vector3d& p) { return o.clip_distance(p) > 0.0; };
  auto add_card = [&](const Eigen::Vector3d& base, Eigen::Vector3d dir) {
    double len = length * rng.uniform(0.85, 1.15);
    double wid = len / o.leaf_aspect;
    if (clip) {
      const Eigen::Vector3d tip = base + len * dir;
      const double dt = o.clip_distance(tip);
      if (dt > 0.0) {
        // Turn the leaf into the tangent plane at its tip: it then lies along the boundary and
        // covers the rim of the crown instead of poking out of it.
        const double h = 0.25 * len;
        Eigen::Vector3d g;
        for (int k = 0; k < 3; ++k) {
          Eigen::Vector3d e = Eigen::Vector3d::Zero();
          e[k] = h;
          g[k] = o.clip_distance(tip + e) - o.clip_distance(tip - e);
        }
        if (g.norm() > 1e-12) {
          g.normalize();
          const Eigen::Vector3d r = dir - std::max(0.0, dir.dot(g)) * g;
          if (r.norm() > 1e-9) dir = r.normalized();
        }
      }
    }
    Eigen::Vector3d side = dir.cross(kUp);
    side = side.norm() < 1e-6 ? any_perpendicular(dir) : side.normalized();
    // Random twist about the leaf axis: cards face every way, so the crown reads from all sides.
    side = (Eigen::AngleAxisd(rng.uniform(-0.5, 0.5) * std::numbers::pi, dir) * side).normalized();
    const Eigen::Vector3d normal = side.cross(dir).normalized();
    const double t = rng.uniform();
    const double shade = rng.uniform(0.9, 1.05);
    const Rgba8 col = leaf_color(look, t, shade);
    if (clip) {
      // Shrink about the base while a corner is outside. The corners lie within
      // 0.5 * hypot(len, wid) of the card's centre, so one distance there usually settles it.
      for (int attempt = 0; attempt < 4; ++attempt) {
        const Eigen::Vector3d c = base + 0.5 * len * dir;
        if (o.clip_distance(c) <= -0.5 * std::hypot(len, wid)) break;
        const Eigen::Vector3d hw = 0.5 * wid * side, end = base + len * dir;
        if (!outside(base - hw) && !outside(base + hw) && !outside(end + hw) && !outside(end - hw)) break;
        len *= 0.6;
        wid *= 0.6;
      }
    }
    append_leaf_card(mesh, base, base + len * dir, 0.5 * wid * side, normal, col);
  };

  for (int id : pre) {
    const auto& nd = skeleton.node(id);
    if (nd.parent < 0 || tips[static_cast<std::size_t>(id)] > o.foliage_tip_count) continue;
    const Eigen::Vector3d a = skeleton.node(nd.parent).position;
    const Eigen::Vector3d seg = nd.position - a;
    if (seg.norm() < 1e-9) continue;
    const Eigen::Vector3d axis = seg.normalized();
    const double want = density + rng.uniform();
    const int count = static_cast<int>(std::floor(want));
    const Eigen::Vector3d ref = any_perpendicular(axis);
    for (int k = 0; k < count; ++k) {
      const Eigen::Vector3d base = a + rng.uniform() * seg;
      const double spin = rng.uniform(0.0, 2.0 * std::numbers::pi);
      const double angle = rng.normal(50.0, 12.0) * std::numbers::pi / 180.0;  // leaf vs. twig
      const Eigen::Vector3d out = Eigen::AngleAxisd(spin, axis) * ref;
      Eigen::Vector3d dir = (std::cos(angle) * axis + std::sin(angle) * out - 0.2 * kUp).normalized();
      if (!dir.allFinite()) dir = out;
      add_card(base, dir);
    }
    if (nd.children.empty()) {
      // A terminal leaf continues the twig.
      add_card(nd.position, (axis + 0.2 * Eigen::Vector3d(rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-1, 1))).normalized());
    }
  }
  if (!mesh.indices.empty()) mesh.submeshes.push_back({0, 0, static_cast<std::uint32_t>(mesh.indices.size())});
  return mesh;
}

}  // namespace treerecon
