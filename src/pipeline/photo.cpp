// Photo / mask / volume -> grown tree (pipeline.h). Moved from apps/treerecon (grow_common.cpp,
// cmd_image.cpp, cmd_volume.cpp) and view/server.cpp, which each had a copy of the sequence.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>

#include "pipeline_util.h"
#include "treerecon/core/error.h"
#include "treerecon/growth/parameters.h"
#include "treerecon/growth/preview.h"
#include "treerecon/pipeline.h"

namespace treerecon {

namespace {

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
// Leaf cards kept per LOD: all, a third, an eighth.
constexpr std::size_t kLodLeafStep[] = {1, 3, 8};
// Seed offset of the further trees of a mask (golden-ratio increment: unrelated streams).
constexpr std::uint64_t kOtherTreeSeedStep = 0x9e3779b97f4a7c15ULL;

// The volume from a cleaned silhouette; shared by the photo and the in-memory mask calls.
void build_photo_volume(PhotoVolume& pv, const std::string& source, const std::string& name,
                        const VolumeOptions& vo, Progress& progress, Report& report, const std::string& step) {
  progress.begin(step + ": volume");
  pv.volume = build_volume(pv.mask.mask, vo, source, &report, &pv.analysis);
  pv.volume.source.path = name;
  pv.volume.source.mode = pv.mask.mode;
  progress.end();
}

}  // namespace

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

PhotoVolume volume_from_photo(const std::string& path, const MaskOptions& mask, const VolumeOptions& volume,
                              Progress& progress, Report* report, const std::string& step) {
  PhotoVolume pv;
  Report scratch;
  Report& r = report ? *report : scratch;
  progress.begin(step + ": silhouette");
  pv.mask = extract_mask(path, mask, &r);
  for (const auto& w : pv.mask.warnings) progress.warn(path + ": " + w);
  r.set("mask/confidence", pv.mask.confidence);
  if (pv.mask.from_photo && pv.mask.confidence < kLowMaskConfidence) {
    char c[16];
    std::snprintf(c, sizeof c, "%.2f", pv.mask.confidence);
    progress.warn(path + ": the automatic mask is uncertain (confidence " + c +
                  "): check it with --mask-out, or give --box X0,Y0,X1,Y1, --pick X,Y, or draw one in `treerecon view " +
                  path + "`");
  }
  build_photo_volume(pv, path, std::filesystem::path(path).filename().string(), volume, progress, r, step);
  return pv;
}

PhotoVolume volume_from_mask(const Mask& mask, const VolumeOptions& volume, const std::string& source,
                             Progress& progress, Report* report) {
  if (mask.empty()) throw InputError(source, "the mask is empty (0 x 0 pixels)");
  PhotoVolume pv;
  Report scratch;
  Report& r = report ? *report : scratch;
  progress.begin("mask: silhouette");
  pv.mask.mode = "mask";
  pv.mask.raw = mask;
  for (auto& p : pv.mask.raw.pixels) p = p >= 128 ? 255 : 0;  // white = tree, as extract_mask reads a mask
  {
    auto s = r.stage("clean");
    // Strength 0: a drawn mask is kept pixel-exact (image/mask.h).
    pv.mask.mask = clean_mask(pv.mask.raw, 0.0, source, pv.mask.warnings, &pv.mask.components);
  }
  for (const auto& w : pv.mask.warnings) progress.warn(source + ": " + w);
  r.set("mask/confidence", pv.mask.confidence);
  build_photo_volume(pv, source, source, volume, progress, r, "mask");
  return pv;
}

PhotoTree tree_from_volume(const Volume& volume, const GrowOptions& a, const std::string& source, Progress& progress,
                           Report* report, const Mask* mask, const std::vector<Mask>& other_trees) {
  PhotoTree out;
  Report& r = report ? *report : out.report;
  out.volume = volume;
  GrowthParameters params;
  {
    auto s = r.stage("parameters");
    params = load_species(a.species);
  }
  GrowthVolume gv;
  gv.distance = [&volume](const Eigen::Vector3d& p) { return volume.distance(p); };
  gv.bounds = volume.bounds();
  gv.height = volume.height();
  gv.trunk_radius = volume.trunk_radius();
  FoliageOptions fo = foliage_options(params, volume.height());
  fo.density_scale = a.leaf_density;
  fo.size_scale = a.leaf_size;

  GrownTree& tree = out.tree;
  std::vector<SilhouetteTree>& others = out.others;
  const bool silhouette = mask && volume.scale_m_per_px > 0 && a.model == TreeModel::Silhouette;
  {
    auto s = r.stage("growth");
    progress.begin("grow: " + a.species + ", " + season_name(a.season) + ", seed " + std::to_string(a.seed));
    try {
      if (silhouette) {
        // A silhouette: the tree is built from its medial axis so its front view is the mask
        // (see silhouette_tree.h); the volume gives the frame and the crown-fill metric.
        SilhouetteRaster raster{mask->width, mask->height, &mask->pixels};
        SilhouetteFrame frame{volume.scale_m_per_px, volume.source.axis_px, volume.source.root_row_px};
        SilhouetteTreeOptions so;
        so.seed = a.seed;
        so.season = a.season;
        SilhouetteTree st = grow_silhouette_tree(raster, frame, params, fo, so, source);
        for (const auto& w : st.warnings) progress.warn(source + ": " + w);
        r.set("silhouette/trunk_width_px", st.wood.trunk_width_px);
        r.set("silhouette/trunk_lean", st.wood.trunk_lean);
        r.set("silhouette/stems", st.wood.stems);
        r.set("silhouette/crown_only", st.wood.crown_only);
        r.set("silhouette/crown_pixels", st.wood.crown_pixels);
        r.set("silhouette/wood_pixels", st.wood.wood_pixels);
        r.set("silhouette/twigs", st.twigs);
        tree.skeleton = std::move(st.skeleton);
        tree.foliage = std::move(st.foliage);
        tree.leaf_cards = st.leaf_cards;
        tree.stats.internodes = static_cast<int>(tree.skeleton.size()) - 1;
        tree.fill = crown_fill(gv, tree.skeleton, tree.foliage);
        for (std::size_t k = 0; k < other_trees.size(); ++k) {
          pipeline_detail::check_cancelled(progress, "grow");
          SilhouetteRaster ro{other_trees[k].width, other_trees[k].height, &other_trees[k].pixels};
          SilhouetteTreeOptions ok = so;
          ok.seed = a.seed + kOtherTreeSeedStep * (k + 1);  // another individual beside the first
          others.push_back(grow_silhouette_tree(ro, frame, params, fo, ok, source));
        }
        r.set("silhouette/trees", 1 + others.size());
      } else {
        tree = grow_tree(gv, params, fo, a.season, a.seed, progress);
      }
    } catch (const InputError& e) {
      if (e.file() == "volume") throw InputError(source, e.detail());  // name the caller's input
      throw;
    }
    progress.end();
  }

  std::vector<Mesh>& meshes = out.lods;
  {
    auto s = r.stage("mesh");
    progress.begin("grow: meshing");
    TubeOptions to;
    std::vector<Mesh> bark;
    if (a.lod) {
      bark = mesh_skeleton_lods(tree.skeleton, to, "tree").meshes;
    } else {
      bark.push_back(mesh_skeleton(tree.skeleton, to));
      bark.back().name = "tree";
    }
    for (std::size_t i = 0; i < bark.size(); ++i) {
      r.set("lod/" + std::to_string(i) + "/bark_triangles", bark[i].triangle_count());
      Mesh m = std::move(bark[i]);
      if (tree.foliage.triangle_count() > 0) m.append(i == 0 ? tree.foliage : thin_foliage(tree.foliage, kLodLeafStep[i]));
      for (const SilhouetteTree& o : others) {
        m.append(a.lod ? mesh_skeleton_lods(o.skeleton, to, "tree").meshes.at(i) : mesh_skeleton(o.skeleton, to));
        if (o.foliage.triangle_count() > 0) m.append(i == 0 ? o.foliage : thin_foliage(o.foliage, kLodLeafStep[i]));
      }
      r.set("lod/" + std::to_string(i) + "/name", m.name);
      r.set("lod/" + std::to_string(i) + "/triangles", m.triangle_count());
      meshes.push_back(std::move(m));
    }
    progress.end();
  }

  {
    auto s = r.stage("measure");
    r.set("growth/cycles", tree.stats.cycles);
    r.set("growth/internodes", tree.stats.internodes);
    r.set("growth/shoots", tree.stats.shoots);
    r.set("growth/stale_buds", tree.stats.stale_buds);
    r.set("growth/dead_buds", tree.stats.dead_buds);
    r.set("growth/crowded_buds", tree.stats.crowded_buds);
    r.set("growth/pruned_internodes", tree.stats.pruned_internodes);
    r.set("growth/internode_cap_reached", tree.stats.internode_cap_reached);
    r.set("growth/fill_points", tree.stats.fill_points);
    r.set("growth/fill_internodes", tree.stats.fill_internodes);
    r.set("growth/fill_steps", tree.stats.fill_steps);
    r.set("leaf_cards", tree.leaf_cards);
    r.set("skeleton/nodes", tree.skeleton.size());
    r.set("skeleton/tips", tree.skeleton.tip_count());
    r.set("skeleton/max_order", tree.skeleton.max_order());
    r.set("crown/covered_fraction_of_volume", tree.fill.covered_fraction);
    r.set("crown/iou_volume", tree.fill.iou);
    if (mask && volume.scale_m_per_px > 0 && a.measure) {
      // The finished tree's front orthographic silhouette against the input silhouette.
      const std::vector<std::uint8_t> tree_px = rasterize_front_silhouette(meshes.front(), mask_view_box(volume, *mask),
                                                                           mask->width, mask->height);
      const double iou = silhouette_iou(tree_px, mask->pixels);
      out.iou_mask = iou;
      r.set("iou_mask", iou);
      // Where the IoU is lost: mask not covered by the tree, tree outside the mask.
      std::size_t both = 0, in_mask = 0, in_tree = 0;
      for (std::size_t i = 0; i < tree_px.size() && i < mask->pixels.size(); ++i) {
        both += (tree_px[i] && mask->pixels[i]) ? 1 : 0;
        in_mask += mask->pixels[i] ? 1 : 0;
        in_tree += tree_px[i] ? 1 : 0;
      }
      r.set("mask/covered_fraction", in_mask ? static_cast<double>(both) / static_cast<double>(in_mask) : 0.0);
      r.set("mask/tree_inside_fraction", in_tree ? static_cast<double>(both) / static_cast<double>(in_tree) : 0.0);
      progress.message("grow: silhouette IoU against the mask " + std::to_string(iou));
    }
  }
  return out;
}

namespace {

PhotoTree grow_photo_volume(PhotoVolume pv, const PhotoOptions& o, const std::string& source, Progress& progress,
                            Report& report) {
  report.set("input/mode", pv.mask.mode);
  report.set("volume/primitives", pv.volume.primitives().size());
  report.set("volume/silhouette_complete", pv.volume.silhouette_complete);
  // A drawn mask with several trees on the same ground: grow each (a photo's segmentation has
  // already picked one tree; MaskOptions::pick chooses another).
  std::vector<Mask> others;
  if (o.other_trees && !pv.mask.from_photo && o.grow.model == TreeModel::Silhouette)
    others = other_trees_in_mask(pv.mask.raw, pv.mask.mask);
  if (!others.empty())
    progress.warn(source + ": the mask shows " + std::to_string(1 + others.size()) +
                  " trees standing on the same ground: grew each from its own silhouette (the volume is "
                  "the largest's)");
  pipeline_detail::check_cancelled(progress, "grow");
  PhotoTree t = tree_from_volume(pv.volume, o.grow, source, progress, &report, &pv.mask.mask, others);
  t.mask = std::move(pv.mask);
  return t;
}

}  // namespace

PhotoTree tree_from_photo(const std::string& path, const PhotoOptions& options, Progress& progress, Report* report) {
  Report own;
  Report& r = report ? *report : own;
  PhotoVolume pv = volume_from_photo(path, options.mask, options.volume, progress, &r);
  PhotoTree t = grow_photo_volume(std::move(pv), options, path, progress, r);
  if (!report) t.report = std::move(own);
  return t;
}

PhotoTree tree_from_mask(const Mask& mask, const PhotoOptions& options, const std::string& source, Progress& progress,
                         Report* report) {
  Report own;
  Report& r = report ? *report : own;
  PhotoVolume pv = volume_from_mask(mask, options.volume, source, progress, &r);
  PhotoTree t = grow_photo_volume(std::move(pv), options, source, progress, r);
  if (!report) t.report = std::move(own);
  return t;
}

}  // namespace treerecon
