#pragma once
// Branch geometry from a scan (`treerecon fit` / `treerecon cloud`, docs/fit.md):
//  1. direct sampling: at every skeleton node a cutting plane through the node, normal to the
//     branch (parallel-transport frames along the Gravelius axes, Hanson and Ma 1995); the
//     points near the node and near the plane, projected onto it; a circle by RANSAC and least
//     squares (circle_fit.h). Nodes without enough points on a long enough arc are unsampled.
//  2. sweeping: a depth-first pass from the root along every axis: samples inside an already
//     swept tube dropped; an axis with >= 3 coherent, reliable samples is judged on them alone
//     and fitted by an L1 non-increasing regression (capped by its parent), else the method's
//     rules (window median, pipe-model bound, base-to-tip clamp with the 0.85 rule); gaps
//     interpolated, free ends tapered, axes without samples given the pipe-model radius; nodes
//     moved onto the centre line through the circle centres; then the nodes whose branch
//     direction (a chord over 2 r) differs from the skeleton edge by > 10 degrees are sampled
//     again normal to the branch and the sweep re-run; finally the nodes whose circle was not
//     kept move onto its arc (the centre of the circle of the swept radius through its points),
//     and so do kept circles' nodes where the swept radius is not the circle's (docs/fit.md has
//     the formulas).
//  3. residuals per slice, branch and tree, for the direct and the swept radii.
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "treerecon/core/cylinder_model.h"
#include "treerecon/core/point_cloud.h"
#include "treerecon/core/progress.h"
#include "treerecon/core/report.h"
#include "treerecon/core/skeleton.h"
#include "treerecon/skeleton/compare.h"

namespace treerecon {

struct FitOptions {
  // Direct sampling. 0 = derived from the data (docs/fit.md).
  double slice_half_width = 0.0;  // half thickness of the slab around the cutting plane (m)
  double sample_distance = 0.0;   // d: points farther than this from the node are ignored (m)
  std::size_t min_points = 10;    // inliers needed for a sampled node
  double min_coverage = 0.25;     // arc covered by the inliers, share of the circle
  int ransac_iterations = 96;
  bool recenter = true;           // move sampled nodes to the fitted circle centres
  // Sweeping.
  double child_ratio = 0.85;      // a lateral thicker than its parent gets this x the parent
  double consistency = 0.25;      // a sample within this share of its neighbours' median is kept
  int window = 3;                 // neighbours on each side for that median
  // An axis with at least this many coherent, reliable samples (mean residual at most
  // reliable_residual x r, coverage at least reliable_coverage) is judged on its coherent samples
  // alone; one with fewer also needs its samples below pipe_tolerance x the pipe model's radius
  // (from the parent, r^2 proportional to the length carried).
  std::size_t min_axis_samples = 3;
  double reliable_residual = 0.2;
  double reliable_coverage = 0.6;
  // ... and mean residual at most reliable_noise x the scan's noise (scan_noise()): a circle
  // through foliage or a clump of twigs can be within 20 % of a large radius, never near the
  // noise of bark.
  double reliable_noise = 4.0;
  // ... and at most this share of the slab's points well inside the circle: bark is a shell; on
  // noisy drone and airborne scans a clump of twigs fills a circle that fits within 20 % of a
  // large radius (pytreedb_oak_uls_leafoff: 672 such crown circles, 25-30 cm).
  double reliable_inside = 0.15;
  double pipe_tolerance = 1.5;
  // Past the last kept circle, a node whose edges own at least this many points takes its radius
  // from their distances to the axis (FitSlice::axis_radius) instead of the pipe model or the
  // taper.
  std::size_t min_axis_points = 5;
  // ... when the points form a shell around the axis: their lower quartile distance at least
  // axis_shell x the median (bark with noise well below the radius: ~0.9; a scatter filling a
  // disc, as crown points around a stem in a sparse airborne scan: 0.64-0.71, which says nothing
  // of a radius: 0.6 read the airborne oak's stem as 1.4 m thick).
  double axis_shell = 0.75;
  // A circle wider than circle_support x the 90th percentile distance of the node's own points
  // to the axis (+ support_margin) is not of this node (sparse airborne scans: a 66 cm circle
  // through crown points at a trunk whose own points lie within 10-20 cm of it). The outer
  // distance, not the median: on a one-sided arc the skeleton runs near the scanned side.
  double circle_support = 2.0;
  double support_margin = 0.01;
  // A cross-section whose circle was not kept (a short arc reads too large a radius, foliage
  // around it) still says where the surface is: the node moves to the centre of the circle of
  // its swept radius r fitted to that circle's points (fit_circle_centre), at most arc_shift x r,
  // the moves median-smoothed and interpolated along the axis (issue #15).
  bool recentre_arcs = true;
  // A lateral's circle that passes the reliability tests except the coverage (a one-sided arc
  // within the bark's noise, a shell) is held to its parent's radius only, as a reliable one,
  // not to the pipe model's (issue #15: on the real scans most such arcs were `above_pipe`).
  bool trust_arcs = true;
  // A kept circle's node moves to the centre of the circle of its swept radius through the
  // circle's inliers (the same centre-only fit; not smoothed along the axis).
  bool refit_kept_centres = true;
  double arc_shift = 1.0;
  // Keep each slice's circle inliers (FitSlice::inlier_points) for measuring other models on
  // the residual table's own points (fit_bench --slices); off in the pipeline (memory).
  bool keep_inliers = false;
  double tip_radius = 0.004;      // free ends taper to this (m)
  std::uint64_t seed = 1;
  bool parallel = true;           // nodes on several threads (same result either way)
};

// What the sweeping made of a cross-section's direct radius (docs/fit.md).
enum class SweepVerdict : std::uint8_t {
  Unsampled,     // no circle
  Kept,          // used (coherent with its axis; on an axis with few samples, also with the parent)
  InsideBranch,  // a lateral's node inside an already swept tube (its parent's, or a duplicate
                 // sibling's): the slice cuts that branch's surface
  Isolated,      // no other sample within `window` nodes, on an axis with enough coherent ones
  Incoherent,    // off the median of its neighbours by more than the tolerance, or none agrees
  AbovePipe,     // on an axis with few samples: above pipe_tolerance x the pipe model's radius
  TooThick,      // more than (1 + consistency) x the axis' bound: a lateral's parent radius at
                 // the junction, the stem's base radius (radii do not grow towards the tips)
  Unsupported,   // wider than the node's own points allow (circle_support x their 90th percentile
                 // distance to the axis + support_margin), or at a node with fewer than
                 // min_axis_points of its own: a circle through other branches or the crown
};
const char* sweep_verdict_name(SweepVerdict v);

// One cross-section (skeleton node).
struct FitSlice {
  bool sampled = false;
  bool consistent = false;    // the direct radius was kept (verdict Kept)
  bool added = false;         // its axis had no usable sample (radius from the parent)
  SweepVerdict verdict = SweepVerdict::Unsampled;
  double direct_radius = std::numeric_limits<double>::quiet_NaN();
  double swept_radius = 0.0;
  double direct_residual = std::numeric_limits<double>::quiet_NaN();  // mean |r_i - r_p|
  double swept_residual = std::numeric_limits<double>::quiet_NaN();
  double coverage = 0.0;      // share of the circle covered by inliers
  double inside_share = 0.0;  // share of the slab's points well inside the circle (a filled clump)
  std::size_t points = 0;     // points in the slab (before RANSAC)
  std::size_t inliers = 0;
  Eigen::Vector3d center = Eigen::Vector3d::Zero();  // fitted centre (or the node)
  // The points nearest to this node's edges (each point goes to its nearest skeleton edge, then
  // to the nearer end): the median of their distances to the axis, and their count. What the
  // scan says of the radius where no circle fits (partial arcs, sparse or noisy data).
  double axis_radius = std::numeric_limits<double>::quiet_NaN();
  double axis_inner = std::numeric_limits<double>::quiet_NaN();  // their lower quartile
  double axis_outer = std::numeric_limits<double>::quiet_NaN();  // their 90th percentile
  std::size_t axis_points = 0;
  // With FitOptions::keep_inliers: the circle's inliers (world coordinates, on the cutting
  // plane) that both residuals are measured on, and the plane's normal.
  std::vector<Eigen::Vector3d> inlier_points;
  Eigen::Vector3d plane_normal = Eigen::Vector3d::UnitZ();
};

struct ResidualStats {
  double mean = 0, median = 0, max = 0, min = 0;
  std::size_t count = 0;
};

struct FitStats {
  ResidualStats slice_direct, slice_swept;    // over sampled slices not inside another branch
  ResidualStats branch_direct, branch_swept;  // over branches with a sampled slice (branch = axis mean)
  std::vector<double> branch_mean_direct, branch_mean_swept;  // per axis (NaN when unsampled)
  std::size_t nodes = 0, sampled = 0, consistent = 0, kept = 0, added_axes = 0, axes = 0;
  // Slices with a reliable circle (reliable_circle()), and of those the ones whose swept radius
  // is within 10 % of the measured one.
  std::size_t reliable = 0, reliable_kept = 0;
  std::size_t arc_recentred = 0;  // nodes moved onto the arc of a circle that was not kept
  double seconds_sampling = 0, seconds_sweeping = 0;
};

struct FitResult {
  Skeleton skeleton;            // swept radii; sampled nodes moved to the circle centres
  std::vector<FitSlice> slices; // one per node, same ids
  FitStats stats;
  double slice_half_width = 0, spacing = 0;  // the values used
  bool trunk_found = true;      // some slice in the lowest fifth of the stem was sampled
  std::size_t resampled = 0;    // nodes sampled again normal to the fitted centre line
  double noise = 0;             // scan_noise() of the final slices (m; infinity: none)
};

// Throws InputError(cloud_source / skeleton_source) when the skeleton does not match the
// cloud (far away, other units) or no node could be sampled at all.
FitResult fit_skeleton(const PointCloud& cloud, const Skeleton& skeleton, const FitOptions& options,
                       Progress& progress, Report& report, const std::string& cloud_source = "cloud",
                       const std::string& skeleton_source = "skeleton");

// Only the sweeping stage, on slices whose direct radii are set (for tests and re-runs):
// fills swept_radius, consistent, added, verdict in `slices` and returns the swept skeleton.
Skeleton sweep_radii(const Skeleton& skeleton, std::vector<FitSlice>& slices, const FitOptions& options);

// The scan's noise as the sweep sees it: the median direct residual of the stem's slices in its
// lowest fifth (at least 5) whose circle fits within reliable_residual x r over
// reliable_coverage of the ring; all such slices when the stem has none; infinity when none.
double scan_noise(const Skeleton& skeleton, const std::vector<FitSlice>& slices, const FitOptions& options);

// A circle the sweep trusts: it fits (mean residual at most reliable_residual x r) over at least
// reliable_coverage of the ring, within reliable_noise x the scan's noise.
bool reliable_circle(const FitSlice& slice, const FitOptions& options, double noise);

ResidualStats residual_stats(std::vector<double> values);

// Writes the residual tables (per slice and per branch: mean, median, max, min, direct vs swept,
// % increase) as text.
std::string residual_table(const FitStats& stats);
void report_fit(const FitResult& fit, Report& report);

// The cylinder model of the swept skeleton with mad, SurfCov, added and UnmodRadius filled from
// the slices. A lateral's first cylinder takes its own node's radius (not the junction's).
CylinderModel fit_cylinder_model(const FitResult& fit);

// The fitted skeleton onto the scan (issue #15: no edge across empty space), against every
// cleaned point (wood and leaves). A node farther than max(floor, radius_factor x r) from every
// point (skeleton/compare.h's support criterion) lies in a gap: a bridge of the wood-only
// skeleton across foliage, a leafy crown's hollow inside, a twig inside a thicker parent. Such
// a node, and every node without a kept circle farther than pull x that tolerance, moves
// towards its nearest point until it is within pull x the tolerance of it (the least move; a
// kept circle's centre moves only when off the points). Then, for `passes` rounds, an edge with
// a sample (every tolerance / 5) still off the points is split there by a new node on that
// sample's nearest point (radius interpolated, or the child's at a junction; an unsampled slice
// appended, so fit.slices keeps one entry per node), unless the sample is farther than
// gap_factor x the tolerance from every point: a gap of the scan itself, which no split mends.
// Deterministic; O(nodes log points) per pass.
struct PullOptions {
  SkeletonSupportOptions support;  // the criterion: max(floor, radius_factor x r)
  double pull = 0.5;    // a moved node ends within pull x the tolerance of its nearest point
  int passes = 6;       // rounds of splits
  double gap_factor = 3.0;
  // Then every edge still off the points follows the shortest path through them (pull.cpp).
  bool reroute = true;
  double hop_factor = 1.5;    // longest hop of the path, x the tolerance
  double max_stretch = 3.0;   // longest path, x the edge's length (+ 2 tolerances)
  double chord_margin = 0.8;  // the thinned path's edges stay within this x the tolerance
  int max_expansions = 400;   // A* steps per edge
};
struct PullStats {
  std::size_t moved = 0, inserted = 0;
  std::size_t rerouted = 0, rerouted_nodes = 0, unrouted = 0;  // edges through the points, their new nodes, edges left
};
PullStats pull_to_points(FitResult& fit, const PointCloud& cloud, const PullOptions& options = {});
// The same against a k-d tree already built over the cloud's finite_positions() relative to
// `origin` (saves building it again where the caller has one).
PullStats pull_to_points(FitResult& fit, const KdTree& points, const Eigen::Vector3d& origin,
                         const PullOptions& options = {});

// Units: the cloud's extent (largest bounding-box side) tells millimetres / feet from metres.
enum class LengthUnit : std::uint8_t { Metre, Centimetre, Millimetre, Foot, Inch };
LengthUnit parse_length_unit(const std::string& text, const std::string& option = "--units");
double metres_per_unit(LengthUnit u);
// A warning text when the extent does not look like a tree in metres, else "".
std::string units_warning(const PointCloud& cloud, const std::string& source);
// Scales world coordinates (origin and positions) by `factor`.
void scale_cloud(PointCloud& cloud, double factor);
void scale_skeleton(Skeleton& skeleton, double factor);

// Throws InputError(skeleton_source) when the skeleton lies away from the cloud or has another
// scale: median node-to-nearest-point distance and extent ratio (docs/fit.md).
void check_skeleton_matches(const PointCloud& cloud, const Skeleton& skeleton, const std::string& skeleton_source);

}  // namespace treerecon
