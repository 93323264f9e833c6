// treerecon mesh SKELETON.{json,ply} -o TREE.{glb,obj,ply} [--radial-segments N] [--lod]
#include "command.h"
#include "treerecon/core/error.h"
#include "treerecon/core/file.h"
#include "treerecon/io/mesh_io.h"
#include "treerecon/io/skeleton_io.h"
#include "treerecon/mesh/tube_mesher.h"

namespace treerecon::cli {
namespace {

struct MeshArgs {
  std::string input;
  std::string output;
  int radial_segments = TubeOptions{}.max_radial_segments;
  int min_radial_segments = TubeOptions{}.min_radial_segments;
  double min_radius = 0.0;
  bool lod = false;
};

void run(const MeshArgs& a, Context& ctx) {
  const std::string ext = file_extension(a.output);
  if (ext != "glb" && ext != "obj" && ext != "ply") {
    throw InputError(a.output, "unknown output format '." + ext + "' (use .glb, .obj or .ply)");
  }
  if (a.lod && ext == "ply") {
    throw InputError(a.output, "PLY holds one mesh; write .glb or .obj for --lod");
  }
  if (a.min_radial_segments > a.radial_segments) {
    throw InputError("--min-radial-segments", "must not exceed --radial-segments (" +
                                                  std::to_string(a.radial_segments) + ")");
  }
  Skeleton skeleton;
  {
    auto stage = ctx.report.stage("read");
    ctx.progress.begin("mesh: reading " + a.input);
    skeleton = read_skeleton(a.input);
    ctx.progress.end();
  }
  ctx.report.set("skeleton/nodes", skeleton.size());
  ctx.report.set("skeleton/tips", skeleton.tip_count());
  ctx.report.set("skeleton/junctions", skeleton.junction_count());
  ctx.report.set("skeleton/axes", skeleton.axes().size());
  ctx.report.set("skeleton/total_length_m", skeleton.total_length());

  TubeOptions opt;
  opt.max_radial_segments = a.radial_segments;
  opt.min_radial_segments = a.min_radial_segments;
  opt.min_radius = a.min_radius;
  std::vector<Mesh> meshes;
  {
    auto stage = ctx.report.stage("mesh");
    ctx.progress.begin(a.lod ? "mesh: building tubes (3 levels of detail)" : "mesh: building tubes");
    if (a.lod) {
      meshes = mesh_skeleton_lods(skeleton, opt, "tree").meshes;
    } else {
      meshes.push_back(mesh_skeleton(skeleton, opt));
      meshes.back().name = "tree";
    }
    ctx.progress.end();
  }
  for (std::size_t i = 0; i < meshes.size(); ++i) {
    const std::string key = "lod/" + std::to_string(i);
    ctx.report.set(key + "/name", meshes[i].name);
    ctx.report.set(key + "/triangles", meshes[i].triangle_count());
    ctx.report.set(key + "/vertices", meshes[i].vertex_count());
  }
  {
    auto stage = ctx.report.stage("write");
    ctx.progress.begin("mesh: writing " + a.output);
    write_meshes(a.output, meshes);
    ctx.progress.end();
  }
  ctx.progress.message("wrote " + a.output + " (" + std::to_string(meshes.front().triangle_count()) +
                       " triangles" + (a.lod ? " at LOD0, 3 levels" : "") + ")");
}

const bool registered = register_command(
    "mesh", "Mesh a branch skeleton into a tree (generalized cylinders)", [](CLI::App& sub) {
      auto args = std::make_shared<MeshArgs>();
      sub.add_option("skeleton", args->input, "Skeleton file (.json or .ply)")->required();
      sub.add_option("-o,--output", args->output, "Output mesh (.glb, .obj or .ply)")->required();
      sub.add_option("--radial-segments", args->radial_segments,
                     "Radial segments of the thickest branches (thinner ones use fewer)")
          ->check(CLI::Range(3, 256))
          ->capture_default_str();
      sub.add_option("--min-radial-segments", args->min_radial_segments,
                     "Radial segments of the thinnest branches")
          ->check(CLI::Range(3, 256))
          ->capture_default_str();
      sub.add_option("--min-radius", args->min_radius, "Skip branches thinner than this (metres)")
          ->check(CLI::NonNegativeNumber)
          ->capture_default_str();
      sub.add_flag("--lod", args->lod, "Write three levels of detail (100 %, ~40 %, ~15 % triangles)");
      return [args](Context& ctx) { run(*args, ctx); };
    });

}  // namespace
}  // namespace treerecon::cli
