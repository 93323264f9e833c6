// treerecon clean: outliers, ground, registration of a second scan, voxel downsampling,
// normals (docs/clean.md).
#include <cstdio>
#include <optional>

#include "command.h"
#include "up_common.h"
#include "treerecon/cloud/clean.h"
#include "treerecon/core/error.h"
#include "treerecon/core/file.h"
#include "treerecon/io/point_cloud_io.h"

namespace treerecon::cli {

namespace {

struct CleanArgs {
  std::string input, second, output;
  std::vector<std::string> sor, radius;
  std::string min_cluster, ground = "auto", voxel, voxel_mode = "average", up = "auto";
  bool normals = false;
};

double parse_number(const std::string& option, const std::string& text) {
  std::size_t used = 0;
  double v = 0;
  try {
    v = std::stod(text, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used != text.size() || !std::isfinite(v)) throw InputError(option, "'" + text + "' is not a number");
  return v;
}

std::size_t parse_count(const std::string& option, const std::string& text) {
  const double v = parse_number(option, text);
  if (v < 0 || v != std::floor(v) || v > 1e12) throw InputError(option, "'" + text + "' is not a whole number >= 0");
  return static_cast<std::size_t>(v);
}

CleanOptions to_options(const CleanArgs& a) {
  CleanOptions o;
  if (!a.sor.empty()) {
    if (a.sor[0] == "off") {
      o.sor = false;
    } else {
      if (a.sor[0] != "auto") o.sor_k = parse_count("--sor", a.sor[0]);
      if (a.sor.size() > 1 && a.sor[1] != "auto") o.sor_std_ratio = parse_number("--sor", a.sor[1]);
    }
  }
  if (!a.radius.empty()) {
    o.radius_outlier = true;
    if (a.radius[0] != "auto") {
      o.radius = parse_number("--radius-outlier", a.radius[0]);
      if (!(*o.radius > 0)) throw InputError("--radius-outlier", "R must be positive");
    }
    if (a.radius.size() > 1 && a.radius[1] != "auto") o.radius_min_neighbours = parse_count("--radius-outlier", a.radius[1]);
  }
  if (!a.min_cluster.empty() && a.min_cluster != "auto") o.min_cluster = parse_count("--min-cluster", a.min_cluster);
  o.ground = a.ground == "auto";
  if (!a.voxel.empty() && a.voxel != "auto") {
    o.voxel = parse_number("--voxel", a.voxel);
    if (*o.voxel < 0) throw InputError("--voxel", "SIZE must be positive (or 0 for none)");
  }
  o.voxel_mode = a.voxel_mode == "closest" ? VoxelMode::Closest : VoxelMode::Average;
  o.normals = a.normals;
  return o;
}

CleanInput read_scan(const std::string& path, Report& report) {
  auto s = report.stage("read");
  // NaN/inf points are dropped and counted (scanners emit them for missed returns).
  ReadStats stats;
  PointCloud cloud = read_point_cloud(path, ReadOptions{.drop_non_finite = true}, &stats);
  return CleanInput{std::move(cloud), path, stats.dropped_non_finite};
}

}  // namespace

static const bool registered = register_command(
    "clean", "Remove outliers, ground and stray clusters, merge a second scan, downsample (docs/clean.md)",
    [](CLI::App& sub) {
      auto a = std::make_shared<CleanArgs>();
      sub.add_option("INPUT", a->input, "Point cloud (.ply .xyz .las .laz)")->required();
      sub.add_option("SECOND_SCAN", a->second, "A second scan of the same tree, registered onto INPUT and merged");
      sub.add_option("-o,--output", a->output, "Output point cloud (.ply .xyz .las)")->required();
      sub.add_option("--sor", a->sor, "Statistical outlier removal: K neighbours, STD ratio (default 16 2; 'off')")
          ->expected(1, 2)
          ->type_name("K STD");
      sub.add_option("--radius-outlier", a->radius,
                     "Radius outlier removal: radius R, MIN_NEIGHBOURS (off by default; 'auto' = 4 x spacing, 4)")
          ->expected(1, 2)
          ->type_name("R MIN");
      sub.add_option("--min-cluster", a->min_cluster,
                     "Drop connected clusters smaller than N points (default max(10, largest/1000); 0 = off)");
      sub.add_option("--ground", a->ground, "Ground removal: auto (if a ground plane is found) or none")
          ->check(CLI::IsMember({"auto", "none"}));
      sub.add_option("--voxel", a->voxel,
                     "Voxel size for clustered downsampling (default: none up to 200k points, else ~150k out; 0 = off)");
      sub.add_option("--voxel-mode", a->voxel_mode, "average (mean of a cell) or closest (point nearest the centre)")
          ->check(CLI::IsMember({"average", "closest"}));
      sub.add_flag("--normals", a->normals, "Estimate normals (PCA), oriented outward from the trunk axis");
      add_up_option(sub, a->up);
      return [a](Context& ctx) {
        const std::string ext = file_extension(a->output);
        if (ext != "ply" && ext != "xyz" && ext != "las") {
          throw InputError(a->output, "output must be .ply, .xyz or .las");
        }
        const CleanOptions options = to_options(*a);
        check_up_option(a->up);
        CleanInput first = read_scan(a->input, ctx.report);
        // Ground and the trunk axis are found Z-up; the second scan shares the first's frame.
        const UpFrame frame = turn_to_z_up(first.cloud, a->up, a->input, ctx);
        std::optional<CleanInput> second;
        if (!a->second.empty()) {
          second = read_scan(a->second, ctx.report);
          frame.to_z_up(second->cloud);
        }
        const std::size_t in = first.cloud.size() + (second ? second->cloud.size() : 0);
        PointCloud out = clean_point_cloud(std::move(first), std::move(second), options, ctx.progress, ctx.report);
        {
          auto s = ctx.report.stage("write");
          frame.from_z_up(out);  // in the input's frame
          write_point_cloud(a->output, out);
        }
        if (!ctx.global.quiet) {
          std::printf("clean: %zu points in, %zu out -> %s\n", in, out.size(), a->output.c_str());
        }
      };
    });

}  // namespace treerecon::cli
