#pragma once
// A synthetic forest plot with known membership, to score `treerecon segment`
// (docs/segment.md): N growth-model trees (dataset.h make_tree) at seeded positions whose
// crowns overlap by at most kCrownOverlap of their radii, each turned by a seeded angle about
// its axis, standing on a gently sloping, undulating ground; one scan of the whole plot:
//   tls  panoramic stations on a grid inside the plot (1.5 m above the ground), angular step
//        `angular_step_deg`, tls_noise() (2 mm range noise, dropouts at grazing angles);
//   als  a line scanner at `als_altitude` m flying along +Y in parallel lines 60 m apart (strips
//        overlapping by 30 %), first returns
//        on a jittered grid of `als_density` pulses per m^2, 3 cm range noise.
// Every point carries the id of the tree its ray hit (0 = ground). Frame: metres, Z up, the
// plot's corner at the origin. Same spec = same bytes (seeded draws per tree and per ray).
#include <cstdint>
#include <string>
#include <vector>

#include "treerecon/core/point_cloud.h"
#include "treerecon/core/progress.h"

namespace treerecon::synth {

enum class PlotScanner : std::uint8_t { Tls, Als };

struct PlotSpec {
  int trees = 20;
  double size = 0.0;             // m, side of the square plot; <= 0: crown discs cover 35 % of it
  std::uint64_t seed = 1;
  std::vector<std::string> species = {"oak"};  // cycled over the trees
  double height_min = 8.0, height_max = 14.0;  // m, tree heights drawn in this range
  int max_cycles = 12;
  bool leaves = false;
  PlotScanner scanner = PlotScanner::Tls;
  double slope_deg = 5.0;        // ground slope, in a seeded direction
  double relief = 0.3;           // m, amplitude of the ground's undulation (wavelength 20 m)
  int stations = 0;              // TLS stations per side of the grid; 0: max(2, round(size / 12 m))
  double angular_step_deg = 0.4; // TLS
  double als_density = 20.0;     // ALS pulses per m^2
  double als_altitude = 300.0;   // m above the plot
};

struct PlotTree {
  int id = 0;                    // 1-based, as in the point labels
  std::string species;
  std::uint64_t seed = 0;
  Eigen::Vector3d base = Eigen::Vector3d::Zero();  // root position (world)
  double height = 0.0;           // m, top above the root
  double dbh = 0.0;              // m (NaN when the tree is lower than 1.3 m)
  double crown_radius = 0.0;     // m, farthest horizontal reach of the mesh from the root
  std::size_t points = 0;        // scan points on this tree
};

struct SynthPlot {
  PlotSpec spec;
  double size = 0.0;
  PointCloud cloud;                // world coordinates (origin 0), intensity = reflectance
  std::vector<std::int32_t> tree;  // per point: 0 ground, else PlotTree::id
  std::vector<PlotTree> trees;
  std::size_t rays = 0;
};

// Throws InputError when the trees do not fit the plot (naming --plot-size) or a species is
// unknown.
SynthPlot make_plot(const PlotSpec& spec, Progress& progress = Progress::silent());

// Writes DIR/plot.ply (binary PLY: double x y z, float intensity, int tree), DIR/truth.csv
// (id,x,y,z,height,dbh,crown_radius,species,seed,points) and DIR/plot.json; each atomically.
void write_plot(const std::string& dir, const SynthPlot& plot);

// The per-point `tree` property of a PLY (as write_plot writes it). Throws InputError when the
// file has no such property.
std::vector<std::int32_t> read_tree_labels(const std::string& ply_path);

}  // namespace treerecon::synth
