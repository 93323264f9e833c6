// treerecon volume: photo or mask -> bounding volume (VOLUME.json), with optional mask, preview,
// shader and mesh outputs.
#include <cstdio>
#include <optional>

#include "command.h"
#include "mask_common.h"
#include "treerecon/core/error.h"
#include "treerecon/core/file.h"
#include "treerecon/image/mask.h"
#include "treerecon/io/mesh_io.h"
#include "treerecon/pipeline.h"
#include "treerecon/sdf/glsl.h"
#include "treerecon/sdf/meshing.h"
#include "treerecon/sdf/render.h"
#include "treerecon/sdf/volume.h"

namespace treerecon::cli {
namespace {

struct VolumeArgs {
  std::string input, output, mask_out, preview, glsl, mesh;
  double height = 10.0;
  std::string primitive = "loft";
  std::string step = "radius";
  std::string edges = "fit";
  double blend = -1;
  std::uint64_t seed = 1;
  double asymmetry = 0.0;
  bool force_mask = false;
  int mesh_resolution = 160;
  std::string preview_size = "512x512";
  MaskArgs mask;
};

PrimitiveKind parse_kind(const std::string& s) {
  if (s == "loft") return PrimitiveKind::Loft;
  if (s == "cylinder") return PrimitiveKind::Cylinder;
  if (s == "sphere") return PrimitiveKind::Sphere;
  if (s == "box") return PrimitiveKind::Box;
  throw InputError("--primitive", "must be loft, cylinder, sphere or box, not '" + s + "'");
}

double parse_step(const std::string& s) {
  if (s == "radius") return 0;
  try {
    std::size_t used = 0;
    const double v = std::stod(s, &used);
    if (used == s.size() && v >= 1 && v <= 10000) return v;
  } catch (const std::exception&) {
  }
  throw InputError("--step", "must be 'radius' or a step in pixels >= 1, not '" + s + "'");
}

const bool registered = register_command(
    "volume", "Photo or silhouette mask -> bounding volume (SDF of cylinders), preview, shader, mesh",
    [](CLI::App& sub) -> CommandBody {
      auto a = std::make_shared<VolumeArgs>();
      sub.add_option("input", a->input, "Photo (JPEG/PNG) or black-and-white mask PNG (white = tree)")->required();
      sub.add_option("-o,--output", a->output, "VOLUME.json")->required();
      sub.add_option("--mask-out", a->mask_out, "Write the cleaned silhouette mask (PNG)");
      sub.add_option("--preview", a->preview, "Write a sphere-traced preview (PNG)");
      sub.add_option("--preview-size", a->preview_size, "WxH of the preview")->default_val("512x512");
      sub.add_option("--glsl", a->glsl, "Write a Shadertoy shader of the volume");
      sub.add_option("--mesh", a->mesh, "Write the volume as a triangle mesh (.obj, .glb, .ply)");
      sub.add_option("--mesh-resolution", a->mesh_resolution, "Voxels along the height for --mesh")
          ->check(CLI::Range(16, 1024))
          ->default_val(160);
      sub.add_option("--height", a->height, "Tree height in metres (the silhouette height maps to it)")
          ->check(CLI::PositiveNumber)
          ->default_val(10.0);
      sub.add_option("--primitive", a->primitive, "loft (steps joined linearly), cylinder, sphere or box")->default_val("loft");
      sub.add_option("--step", a->step, "'radius' (the smaller radius) or a fixed step in pixels")->default_val("radius");
      sub.add_option("--edges", a->edges,
                     "Row radii reach: 'fit' (the edges that maximise the front IoU) or 'outer' (the outermost pixels)")
          ->check(CLI::IsMember({"fit", "outer"}))
          ->default_val("fit");
      sub.add_option("--blend", a->blend, "Smooth-minimum radius k in metres (default: the median step height)");
      sub.add_option("--seed", a->seed, "Seed of the asymmetry disturbance")->default_val(1);
      sub.add_option("--asymmetry", a->asymmetry, "Amplitude of the disturbance of the rotational symmetry, 0 to 0.5")
          ->check(CLI::Range(0.0, 0.5))
          ->default_val(0.0);
      sub.add_flag("--mask", a->force_mask, "Treat INPUT as a mask (grey levels >= 50 % are tree)");
      add_mask_options(sub, a->mask);
      return [a](Context& ctx) {
        const PrimitiveKind kind = parse_kind(a->primitive);
        const double step = parse_step(a->step);
        if (a->blend != -1 && !(a->blend >= 0)) throw InputError("--blend", "must be >= 0 metres");
        int pw = 0, ph = 0;
        char extra = 0;
        if (std::sscanf(a->preview_size.c_str(), "%dx%d%c", &pw, &ph, &extra) != 2 || pw < 1 || ph < 1 || pw > 16384 || ph > 16384)
          throw InputError("--preview-size", "must be WxH with 1..16384 pixels each, not '" + a->preview_size + "'");
        if (!a->mesh.empty()) {
          const std::string ext = file_extension(a->mesh);
          if (ext != "obj" && ext != "glb" && ext != "ply") throw InputError(a->mesh, "--mesh must end in .obj, .glb or .ply");
        }
        MaskOptions mo;
        mo.force_mask = a->force_mask;
        apply_mask_options(a->mask, mo);
        VolumeOptions vo;
        vo.height_m = a->height;
        vo.kind = kind;
        vo.step_px = step;
        vo.blend_m = a->blend;
        vo.asymmetry = {a->seed, a->asymmetry};
        vo.edges = a->edges == "outer" ? EdgeRule::Outer : EdgeRule::Fit;
        const PhotoVolume pv = volume_from_photo(a->input, mo, vo, ctx.progress, &ctx.report, "volume");
        const MaskResult& mr = pv.mask;
        const Volume& v = pv.volume;
        const SilhouetteAnalysis& sa = pv.analysis;
        if (!v.silhouette_complete)
          ctx.progress.warn(a->input + ": the silhouette touches the image border, so the tree is cut off; the volume ends there");
        {
          auto s = ctx.report.stage("write");
          save_volume(a->output, v);
        }
        double iou = 0;
        {
          auto s = ctx.report.stage("iou");
          iou = mask_iou(front_projection(v), mr.mask);
        }
        if (!a->mask_out.empty()) write_png(a->mask_out, mr.mask);
        if (!a->preview.empty()) {
          auto s = ctx.report.stage("preview");
          ctx.progress.begin("volume: preview");
          RenderOptions ro;
          ro.azimuth_deg = 30;
          ro.width = pw;
          ro.height = ph;
          write_png(a->preview, render_volume(v, ro));
        }
        if (!a->glsl.empty()) {
          auto s = ctx.report.stage("glsl");
          const std::string code = volume_to_glsl(v);
          write_file_atomically(a->glsl, [&](std::ostream& out) { out << code; });
        }
        if (!a->mesh.empty()) {
          auto s = ctx.report.stage("mesh");
          ctx.progress.begin("volume: mesh");
          const Mesh m = mesh_volume(v, a->mesh_resolution);
          write_mesh(a->mesh, m);
          ctx.report.set("mesh/triangles", m.triangle_count());
        }
        ctx.progress.end();
        ctx.report.set("input/mode", mr.mode);
        ctx.report.set("input/width", mr.mask.width);
        ctx.report.set("input/height", mr.mask.height);
        ctx.report.set("mask/pixels", mr.mask.count());
        ctx.report.set("mask/components", mr.components);
        ctx.report.set("silhouette_complete", v.silhouette_complete);
        ctx.report.set("iou_front", iou);
        ctx.report.set("iou_rows", sa.iou_rows);  // the bound for this axis and edge rule
        ctx.report.set("iou_row_hull", analyse_silhouette(mr.mask, a->input, EdgeRule::Outer).iou_rows);
        ctx.report.set("primitives", v.primitives().size());
        ctx.report.set("height_m", v.height());
        ctx.report.set("trunk_radius_m", v.trunk_radius());
        ctx.report.set("marker_height_m", v.marker_height);
        ctx.report.set("blend_m", v.blend());
        ctx.report.set("warnings", mr.warnings);
        ctx.progress.message("volume: " + std::to_string(v.primitives().size()) + " primitives, front IoU " +
                             std::to_string(iou) + " -> " + a->output);
      };
    });

}  // namespace
}  // namespace treerecon::cli
