#pragma once
// Shared by `treerecon cloud` and `treerecon fit`: fit a skeleton to a cloud (direct sampling +
// sweeping), mesh it with closed junctions, measure it, and write every requested output
// (docs/fit.md). Everything is computed before the first file is written.
#include <optional>
#include <string>

#include "command.h"
#include "up_common.h"
#include "treerecon/core/point_cloud.h"
#include "treerecon/core/skeleton.h"
#include "treerecon/fit/fit.h"
#include "treerecon/growth/foliage.h"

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
// Reads a cloud (non-finite points dropped and counted), applies --units or warns when the
// extent does not look like metres.
PointCloud read_cloud_in_metres(const std::string& path, const FitArgs& args, Context& ctx);
// A scan of several trees (cloud/trees.h): warns, and keeps only the tree nearest the cloud's
// centre (or `root`, when given; world coordinates). A single tree is left as it is.
void keep_one_tree(PointCloud& cloud, const std::string& source, const std::optional<Eigen::Vector3d>& root,
                   std::uint64_t seed, Context& ctx);
// The scan's leaves (`cloud --leaves scan`): every cleaned point, which of them are leaves, and
// the season of the cards.
struct ScanLeaves {
  const PointCloud* cloud = nullptr;  // all points (wood and leaves), the fit got the wood only
  std::vector<bool> leaf;             // one per point of *cloud
  Season season = Season::Summer;
};

// Fits, meshes, measures (surface distances when a report is written) and writes. `cloud` and
// `skeleton` are Z-up; the outputs are turned back by `frame` into the input's frame. With
// `leaves`, the mesh also carries leaf cards at the leaf points (fit/scan_foliage.h) and the
// crown figures and surface distances are of every point.
void fit_and_write(const PointCloud& cloud, const Skeleton& skeleton, const std::string& cloud_source,
                   const std::string& skeleton_source, const FitArgs& args, Context& ctx,
                   const UpFrame& frame = UpFrame(), const ScanLeaves* leaves = nullptr);

}  // namespace treerecon::cli
