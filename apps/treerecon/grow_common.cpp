#include "grow_common.h"

#include "treerecon/core/error.h"
#include "treerecon/core/file.h"
#include "treerecon/growth/preview.h"
#include "treerecon/growth/splines.h"
#include "treerecon/io/mesh_io.h"

namespace treerecon::cli {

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

GrowOptions grow_options(const GrowArgs& a, const Context& ctx) {
  GrowOptions o;
  o.species = a.species;
  o.season = parse_season(a.season);
  o.seed = a.seed;
  o.lod = a.lod;
  o.leaf_density = a.leaf_density;
  o.leaf_size = a.leaf_size;
  o.model = a.tree == "volume" ? TreeModel::Volume : TreeModel::Silhouette;
  // Rasterising the finished tree at the mask's resolution is a third of a second on a 1024^2
  // photo, as much as the growth itself: only for --report.
  o.measure = !ctx.global.report_path.empty();
  return o;
}

void write_grown_tree(const PhotoTree& t, const GrowArgs& a, Context& ctx) {
  {
    auto s = ctx.report.stage("write");
    if (!a.volume_out.empty()) save_volume(a.volume_out, t.volume);
    if (!a.splines.empty()) write_splines(a.splines, t.tree.skeleton);
    if (!a.preview.empty()) write_preview(a.preview, t.lods.front());
    write_meshes(a.output, t.lods);
  }
  ctx.progress.message("grow: " + std::to_string(t.tree.stats.internodes) + " internodes, " +
                       std::to_string(t.tree.leaf_cards) + " leaf cards, " +
                       std::to_string(t.lods.front().triangle_count()) + " triangles -> " + a.output);
}

}  // namespace treerecon::cli
