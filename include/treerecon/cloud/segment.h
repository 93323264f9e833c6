#pragma once
// Individual trees from a plot scan (docs/segment.md). Z-up, metres. Stages:
//   ground   grid minimum (cells sized from the point density) filtered by a progressive
//            morphological opening (Zhang et al. 2003, "A progressive morphological filter for
//            removing nonground measurements from airborne LIDAR data", IEEE TGRS 41(4)): a
//            cell whose lowest point stands higher above the opened surface than the slope
//            allows over the window is not ground. Empty and rejected cells are filled from
//            their neighbours and the surface smoothed, so slopes and gentle relief are followed
//            (not one plane). Points less than `ground_band` above it are ground.
//   stems    (terrestrial) non-ground points 1-2 m above the ground, clustered (single linkage);
//            a cluster is a stem when it is narrow and fills the band's height; stems closer
//            than `min_stem_distance` are one tree. DBH: circle fitted (RANSAC + least squares)
//            to the stem's points 1.2-1.4 m up.
//   tops     (airborne) local maxima of a canopy height model (max height per cell, holes
//            closed, smoothed) in a window growing with height; two tops are one tree unless
//            the canopy between them dips by more than a quarter of the lower one, or 1.5 m.
//   assign   terrestrial: shortest paths from the stems through a k-nearest-neighbour graph of
//            the points (multi-source Dijkstra; Tao et al. 2015, "Segmenting tree crowns from
//            terrestrial and mobile LiDAR data by exploring ecological theories", ISPRS J. 110),
//            so interlocking crowns are split where the paths are, not by a straight cut; point
//            groups the graph does not reach go to the tree of the nearest reached point.
//            Airborne: seeded region growing on the canopy model from the tops, highest cells
//            first (a marker-controlled watershed, as lidR's dalponte2016 / watershed), and
//            each point takes its cell's tree.
// Cost: k-d tree queries, a heap-based Dijkstra and grid passes, O(n log n).
#include <cstdint>
#include <limits>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "treerecon/core/point_cloud.h"
#include "treerecon/core/progress.h"

namespace treerecon {

enum class SegmentMode : std::uint8_t { Auto, Tls, Als };
const char* segment_mode_name(SegmentMode mode) noexcept;  // "auto", "tls", "als"
// "auto", "tls" or "als"; throws InputError("--mode", ...).
SegmentMode parse_segment_mode(const std::string& text);

struct SegmentOptions {
  SegmentMode mode = SegmentMode::Auto;
  double ground_band = 0.2;         // m: points this close above the ground surface are ground
  double ground_max_window = 16.0;  // m: largest opening window (wider than the largest crown)
  double ground_slope = 0.35;       // terrain slope the filter accepts (rise / run)
  double ground_step = 0.3;         // m: height tolerance at the smallest window
  double stem_band_low = 1.0;       // m above the ground
  double stem_band_high = 2.0;
  double stem_link = 0.1;           // m: single-linkage distance of band points
  double max_stem_width = 1.0;      // m: wider band clusters are not one stem
  double min_stem_distance = 0.8;   // m: closer stems are one tree (a low fork)
  double max_edge = 0.3;            // m: longest graph edge between points
  int graph_k = 10;                 // neighbours per point in the graph
  double attach_distance = 3.0;     // m: unreached points farther from any tree stay unassigned
  double min_tree_height = 2.0;     // m: lower canopy tops are not trees
  std::uint64_t seed = 1;           // the DBH circle fit's RANSAC
};

struct SegmentedTree {
  int id = 0;                       // 1-based, as in labels
  Eigen::Vector2d position = Eigen::Vector2d::Zero();  // relative to the cloud's origin
  double ground_z = 0.0;            // relative z of the ground at the position
  double height = 0.0;              // m: highest point above the ground
  double dbh = std::numeric_limits<double>::quiet_NaN();  // m; NaN where no stem circle fits
  bool stem = false;                // found from a stem (else from a canopy top)
  std::size_t points = 0;
};

struct SegmentResult {
  SegmentMode mode = SegmentMode::Tls;  // the mode used (Auto resolved)
  // Per point: -1 ground, 0 not assigned to a tree, 1..trees.size() the tree.
  std::vector<std::int32_t> labels;
  std::vector<float> height;            // per point, above the ground surface (m)
  std::vector<SegmentedTree> trees;
  std::size_t ground_points = 0, unassigned_points = 0;
  double ground_cell = 0.0;             // m, the grid used
  double ground_cell_share = 0.0;       // occupied grid cells that passed the ground filter
  std::size_t stems_found = 0, tops_found = 0;
  std::vector<std::pair<std::string, double>> stage_seconds;  // ground, stems/tops, assign
};

// Throws InputError(source, ...) for an empty cloud, a cloud without a ground (too few cells
// pass the filter) or without any tree. One tree is a valid plot.
SegmentResult segment_plot(const PointCloud& cloud, const SegmentOptions& options, const std::string& source,
                           Progress& progress = Progress::silent());

// Scoring against known membership (synth --plot): truth and predicted labels per point
// (<= 0: ground or none). True trees are matched to predicted trees greedily by shared points,
// largest first, one to one; a true tree is found when its match holds >= 50 % of its points.
struct SegmentScore {
  std::size_t true_trees = 0, predicted_trees = 0, found = 0;
  double found_share = 0.0;                // found / true_trees
  double min_point_share = 0.0;            // over found trees: share of the tree's points in its match
  double mean_point_share = 0.0;
  std::vector<double> point_share;         // per true tree (sorted by truth id), 0 when not matched
};
SegmentScore score_segmentation(const std::vector<std::int32_t>& truth, const std::vector<std::int32_t>& predicted);

}  // namespace treerecon
