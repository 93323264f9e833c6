#pragma once
// Shared by `treerecon cloud` and `treerecon fit`: the fit options and the outputs (docs/fit.md).
// The work is tree_from_cloud / fit_tree (pipeline.h): everything is computed before the first
// file is written.
#include <optional>
#include <string>

#include "command.h"
#include "up_common.h"
#include "treerecon/pipeline.h"

namespace treerecon::cli {

struct FitArgs {
  std::string output, skeleton_out, qsm, error_map, units;
  std::string up = "auto";  // --up (up_common.h)
  int subdivide = 0;
  int segments = 16;
  double tip_radius = FitOptions{}.tip_radius;
  double slice_width = 0.0, distance = 0.0;
  std::size_t min_points = FitOptions{}.min_points;
  bool no_recenter = false;
  std::uint64_t seed = 1;
};

void add_fit_options(CLI::App& sub, FitArgs& args);
// Checks output names and option values before any work.
void check_fit_args(const FitArgs& args);
// The factor to metres from --units, or nullopt when not given.
std::optional<double> units_factor(const FitArgs& args);
// The library's options (pipeline.h); the accuracy figures only for --report.
CloudOptions cloud_options(const FitArgs& args, const Context& ctx);
// Reads a cloud (non-finite points dropped, with a warning).
PointCloud read_cloud(const std::string& path, Context& ctx);
// Writes every requested output of `tree` and prints its summary (unless --quiet).
void write_tree(const CloudTree& tree, const FitArgs& args, Context& ctx);

}  // namespace treerecon::cli
