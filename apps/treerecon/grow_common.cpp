#include "grow_common.h"

#include <algorithm>
#include <cmath>

#include "treerecon/core/error.h"
#include "treerecon/core/file.h"
#include "treerecon/growth/foliage.h"
#include "treerecon/growth/growth.h"
#include "treerecon/growth/parameters.h"
#include "treerecon/growth/preview.h"
#include "treerecon/growth/silhouette_tree.h"
#include "treerecon/growth/splines.h"
#include "treerecon/io/mesh_io.h"
#include "treerecon/mesh/tube_mesher.h"

namespace treerecon::cli {

namespace {

// Every `step`-th leaf card (4 vertices, 2 triangles each), scaled up by sqrt(step) about its
// centre so the crown keeps roughly the same coverage: fewer, larger leaves for distant LODs.
Mesh thin_foliage(const Mesh& leaves, std::size_t step) {
  Mesh out = leaves;
  out.positions.clear();
  out.normals.clear();
  out.uvs.clear();
  out.colors.clear();
  out.indices.clear();
  const std::size_t cards = leaves.vertex_count() / 4;
  const float grow = static_cast<float>(std::sqrt(static_cast<double>(step)));
  for (std::size_t c = 0; c < cards; c += step) {
    const std::size_t v0 = 4 * c;
    Eigen::Vector3f centre = Eigen::Vector3f::Zero();
    for (std::size_t k = 0; k < 4; ++k) centre += leaves.positions[v0 + k] / 4.0f;
    const auto base = static_cast<std::uint32_t>(out.positions.size());
    for (std::size_t k = 0; k < 4; ++k) {
      out.positions.push_back(centre + grow * (leaves.positions[v0 + k] - centre));
      if (!leaves.normals.empty()) out.normals.push_back(leaves.normals[v0 + k]);
      if (!leaves.uvs.empty()) out.uvs.push_back(leaves.uvs[v0 + k]);
      if (!leaves.colors.empty()) out.colors.push_back(leaves.colors[v0 + k]);
    }
    out.indices.insert(out.indices.end(), {base, base + 1, base + 2, base, base + 2, base + 3});
  }
  for (auto& s : out.submeshes) {
    s.first_index = 0;
    s.index_count = static_cast<std::uint32_t>(out.indices.size());
  }
  if (out.submeshes.size() > 1) out.submeshes.resize(1);
  return out;
}

// The input photo's frame in metres: root at the origin, image rows top-down.
ViewBox mask_view_box(const Volume& v, const Mask& mask) {
  const double s = v.scale_m_per_px;
  ViewBox box;
  box.x_min = -v.source.axis_px * s;
  box.x_max = (mask.width - v.source.axis_px) * s;
  box.y_max = v.source.root_row_px * s;
  box.y_min = (v.source.root_row_px - mask.height) * s;
  return box;
}

// Other trees of a drawn mask (other_trees_in_mask): share of the drawing, ground tolerance
// (part of the kept tree's height) and the smallest height grown (issue #16: trees >= 40 px).
constexpr double kOtherTreeMinArea = 0.01;
constexpr double kOtherTreeGround = 0.02;
constexpr int kOtherTreeMinRows = 40;

}  // namespace

std::vector<Mask> other_trees_in_mask(const Mask& raw, const Mask& kept) {
  std::vector<Mask> out;
  if (raw.empty() || raw.width != kept.width || raw.height != kept.height) return out;
  int ktop = kept.height, kbottom = -1;
  for (int y = 0; y < kept.height; ++y)
    for (int x = 0; x < kept.width; ++x)
      if (kept.at(x, y)) ktop = std::min(ktop, y), kbottom = std::max(kbottom, y);
  if (kbottom < 0) return out;
  const double tol = std::max(2.0, kOtherTreeGround * (kbottom - ktop + 1));
  const std::size_t total = raw.count();
  const int w = raw.width, h = raw.height;
  std::vector<int> label(raw.pixels.size(), -1);
  struct Piece {
    std::vector<std::size_t> px;
    int top, bottom;
  };
  std::vector<Piece> pieces;
  for (std::size_t s = 0; s < raw.pixels.size(); ++s) {
    if (!raw.pixels[s] || label[s] >= 0) continue;
    Piece pc{{s}, h, -1};
    bool touches_kept = false;
    label[s] = 0;
    for (std::size_t k = 0; k < pc.px.size(); ++k) {  // 8-connected flood fill
      const std::size_t i = pc.px[k];
      const int x = static_cast<int>(i % static_cast<std::size_t>(w)), y = static_cast<int>(i / static_cast<std::size_t>(w));
      pc.top = std::min(pc.top, y), pc.bottom = std::max(pc.bottom, y);
      touches_kept = touches_kept || kept.pixels[i] != 0;
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          const int nx = x + dx, ny = y + dy;
          if (nx < 0 || ny < 0 || nx >= w || ny >= h) continue;
          const std::size_t j = static_cast<std::size_t>(ny) * static_cast<std::size_t>(w) + static_cast<std::size_t>(nx);
          if (raw.pixels[j] && label[j] < 0) label[j] = 0, pc.px.push_back(j);
        }
    }
    if (touches_kept || static_cast<double>(pc.px.size()) < kOtherTreeMinArea * static_cast<double>(total)) continue;
    if (pc.bottom < kbottom - tol || pc.bottom - pc.top + 1 < kOtherTreeMinRows) continue;
    pieces.push_back(std::move(pc));
  }
  std::stable_sort(pieces.begin(), pieces.end(), [](const Piece& a, const Piece& b) { return a.px.size() > b.px.size(); });
  for (const Piece& pc : pieces) {
    Mask m(w, h);
    for (std::size_t i : pc.px) m.pixels[i] = 255;
    out.push_back(std::move(m));
  }
  return out;
}

void add_grow_options(CLI::App& sub, GrowArgs& a) {
  sub.add_option("-o,--output", a.output, "Tree mesh (.glb or .obj; .ply without --lod)")->required();
  sub.add_option("--species", a.species, "Species preset (oak maple birch pine willow apple acacia) or PARAMS.json")
      ->default_val("oak");
  sub.add_option("--season", a.season, "spring, summer, autumn or winter")
      ->check(CLI::IsMember({"spring", "summer", "autumn", "winter"}))
      ->default_val("summer");
  sub.add_option("--seed", a.seed, "Seed: same input and seed, same bytes; other seeds, other individuals")->default_val(1);
  sub.add_option("--preview", a.preview, "Write a CPU-rendered preview (front and three-quarter views, PNG)");
  sub.add_option("--splines", a.splines, "Write the branches as splines (SPLINES.json)");
  sub.add_flag("--lod", a.lod, "Three levels of detail in one file (~100 %, 40 %, 15 % of the bark triangles)");
  sub.add_option("--leaf-density", a.leaf_density, "Multiply the season's leaf count")
      ->check(CLI::Range(0.0, 10.0))
      ->default_val(1.0);
  sub.add_option("--leaf-size", a.leaf_size, "Multiply the season's leaf size")->check(CLI::Range(0.05, 10.0))->default_val(1.0);
}

void check_grow_outputs(const GrowArgs& a) {
  const std::string ext = file_extension(a.output);
  if (ext != "glb" && ext != "obj" && ext != "ply") {
    throw InputError(a.output, "unknown output format '." + ext + "' (use .glb or .obj)");
  }
  if (a.lod && ext == "ply") throw InputError(a.output, "PLY holds one mesh; write .glb or .obj for --lod");
  if (!a.preview.empty() && file_extension(a.preview) != "png") throw InputError(a.preview, "--preview must end in .png");
  if (!a.splines.empty() && file_extension(a.splines) != "json") throw InputError(a.splines, "--splines must end in .json");
  if (!a.volume_out.empty() && file_extension(a.volume_out) != "json") {
    throw InputError(a.volume_out, "--volume-out must end in .json");
  }
}

void grow_and_write(const Volume& volume, const std::optional<Mask>& mask, const std::string& source,
                    const GrowArgs& a, Context& ctx, const std::vector<Mask>& other_trees) {
  GrowthParameters params;
  {
    auto s = ctx.report.stage("parameters");
    params = load_species(a.species);
  }
  const Season season = parse_season(a.season);
  GrowthVolume gv;
  gv.distance = [&volume](const Eigen::Vector3d& p) { return volume.distance(p); };
  gv.bounds = volume.bounds();
  gv.height = volume.height();
  gv.trunk_radius = volume.trunk_radius();
  FoliageOptions fo = foliage_options(params, volume.height());
  fo.density_scale = a.leaf_density;
  fo.size_scale = a.leaf_size;

  GrownTree tree;
  std::vector<SilhouetteTree> others;  // further trees of the mask, same frame
  {
    auto s = ctx.report.stage("growth");
    ctx.progress.begin("grow: " + a.species + ", " + a.season + ", seed " + std::to_string(a.seed));
    try {
      if (mask && volume.scale_m_per_px > 0 && a.tree == "silhouette") {
        // A silhouette: the tree is built from its medial axis so its front view is the mask
        // (see silhouette_tree.h); the volume gives the frame and the crown-fill metric.
        SilhouetteRaster raster{mask->width, mask->height, &mask->pixels};
        SilhouetteFrame frame{volume.scale_m_per_px, volume.source.axis_px, volume.source.root_row_px};
        SilhouetteTreeOptions so;
        so.seed = a.seed;
        so.season = season;
        SilhouetteTree st = grow_silhouette_tree(raster, frame, params, fo, so, source);
        for (const auto& w : st.warnings) ctx.progress.warn(source + ": " + w);
        ctx.report.set("silhouette/trunk_width_px", st.wood.trunk_width_px);
        ctx.report.set("silhouette/trunk_lean", st.wood.trunk_lean);
        ctx.report.set("silhouette/stems", st.wood.stems);
        ctx.report.set("silhouette/crown_only", st.wood.crown_only);
        ctx.report.set("silhouette/crown_pixels", st.wood.crown_pixels);
        ctx.report.set("silhouette/wood_pixels", st.wood.wood_pixels);
        ctx.report.set("silhouette/twigs", st.twigs);
        tree.skeleton = std::move(st.skeleton);
        tree.foliage = std::move(st.foliage);
        tree.leaf_cards = st.leaf_cards;
        tree.stats.internodes = static_cast<int>(tree.skeleton.size()) - 1;
        tree.fill = crown_fill(gv, tree.skeleton, tree.foliage);
        for (std::size_t k = 0; k < other_trees.size(); ++k) {
          SilhouetteRaster r{other_trees[k].width, other_trees[k].height, &other_trees[k].pixels};
          SilhouetteTreeOptions ok = so;
          ok.seed = a.seed + 0x9e3779b97f4a7c15ULL * (k + 1);  // another individual beside the first
          others.push_back(grow_silhouette_tree(r, frame, params, fo, ok, source));
        }
        ctx.report.set("silhouette/trees", 1 + others.size());
      } else {
        tree = grow_tree(gv, params, fo, season, a.seed, ctx.progress);
      }
    } catch (const InputError& e) {
      if (e.file() == "volume") throw InputError(source, e.detail());  // name the user's file
      throw;
    }
    ctx.progress.end();
  }

  std::vector<Mesh> meshes;
  {
    auto s = ctx.report.stage("mesh");
    ctx.progress.begin("grow: meshing");
    TubeOptions to;
    std::vector<Mesh> bark;
    if (a.lod) {
      bark = mesh_skeleton_lods(tree.skeleton, to, "tree").meshes;
    } else {
      bark.push_back(mesh_skeleton(tree.skeleton, to));
      bark.back().name = "tree";
    }
    const std::size_t thin[] = {1, 3, 8};  // leaf cards kept per LOD: all, a third, an eighth
    for (std::size_t i = 0; i < bark.size(); ++i) {
      ctx.report.set("lod/" + std::to_string(i) + "/bark_triangles", bark[i].triangle_count());
      Mesh m = std::move(bark[i]);
      if (tree.foliage.triangle_count() > 0) m.append(i == 0 ? tree.foliage : thin_foliage(tree.foliage, thin[i]));
      for (const SilhouetteTree& o : others) {
        m.append(a.lod ? mesh_skeleton_lods(o.skeleton, to, "tree").meshes.at(i) : mesh_skeleton(o.skeleton, to));
        if (o.foliage.triangle_count() > 0) m.append(i == 0 ? o.foliage : thin_foliage(o.foliage, thin[i]));
      }
      ctx.report.set("lod/" + std::to_string(i) + "/name", m.name);
      ctx.report.set("lod/" + std::to_string(i) + "/triangles", m.triangle_count());
      meshes.push_back(std::move(m));
    }
    ctx.progress.end();
  }

  {
    auto s = ctx.report.stage("measure");
    ctx.report.set("growth/cycles", tree.stats.cycles);
    ctx.report.set("growth/internodes", tree.stats.internodes);
    ctx.report.set("growth/shoots", tree.stats.shoots);
    ctx.report.set("growth/stale_buds", tree.stats.stale_buds);
    ctx.report.set("growth/dead_buds", tree.stats.dead_buds);
    ctx.report.set("growth/crowded_buds", tree.stats.crowded_buds);
    ctx.report.set("growth/pruned_internodes", tree.stats.pruned_internodes);
    ctx.report.set("growth/internode_cap_reached", tree.stats.internode_cap_reached);
    ctx.report.set("growth/fill_points", tree.stats.fill_points);
    ctx.report.set("growth/fill_internodes", tree.stats.fill_internodes);
    ctx.report.set("growth/fill_steps", tree.stats.fill_steps);
    ctx.report.set("leaf_cards", tree.leaf_cards);
    ctx.report.set("skeleton/nodes", tree.skeleton.size());
    ctx.report.set("skeleton/tips", tree.skeleton.tip_count());
    ctx.report.set("skeleton/max_order", tree.skeleton.max_order());
    ctx.report.set("crown/covered_fraction_of_volume", tree.fill.covered_fraction);
    ctx.report.set("crown/iou_volume", tree.fill.iou);
    // Only for --report: rasterising the finished tree at the mask's resolution is a third of a
    // second on a 1024^2 photo, as much as the growth itself.
    if (mask && volume.scale_m_per_px > 0 && !ctx.global.report_path.empty()) {
      // The finished tree's front orthographic silhouette against the input silhouette.
      const std::vector<std::uint8_t> tree_px = rasterize_front_silhouette(meshes.front(), mask_view_box(volume, *mask),
                                                                           mask->width, mask->height);
      const double iou = silhouette_iou(tree_px, mask->pixels);
      ctx.report.set("iou_mask", iou);
      // Where the IoU is lost: mask not covered by the tree, tree outside the mask.
      std::size_t both = 0, in_mask = 0, in_tree = 0;
      for (std::size_t i = 0; i < tree_px.size() && i < mask->pixels.size(); ++i) {
        both += (tree_px[i] && mask->pixels[i]) ? 1 : 0;
        in_mask += mask->pixels[i] ? 1 : 0;
        in_tree += tree_px[i] ? 1 : 0;
      }
      ctx.report.set("mask/covered_fraction", in_mask ? static_cast<double>(both) / static_cast<double>(in_mask) : 0.0);
      ctx.report.set("mask/tree_inside_fraction", in_tree ? static_cast<double>(both) / static_cast<double>(in_tree) : 0.0);
      ctx.progress.message("grow: silhouette IoU against the mask " + std::to_string(iou));
    }
  }

  {
    auto s = ctx.report.stage("write");
    if (!a.volume_out.empty()) save_volume(a.volume_out, volume);
    if (!a.splines.empty()) write_splines(a.splines, tree.skeleton);
    if (!a.preview.empty()) write_preview(a.preview, meshes.front());
    write_meshes(a.output, meshes);
  }
  ctx.progress.message("grow: " + std::to_string(tree.stats.internodes) + " internodes, " +
                       std::to_string(tree.leaf_cards) + " leaf cards, " +
                       std::to_string(meshes.front().triangle_count()) + " triangles -> " + a.output);
}

}  // namespace treerecon::cli
