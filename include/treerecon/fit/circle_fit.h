#pragma once
// Circle fitting on a cross-section of a branch: RANSAC on three-point circles (Fischler and
// Bolles 1981) for robustness against points of other branches and leaves, then geometric
// least squares (Gauss-Newton on sum (|p - c| - r)^2, as in Chernov 2010 ch. 4) on the inliers.
#include <cstdint>
#include <optional>
#include <vector>

#include <Eigen/Core>

namespace treerecon {

struct CircleFitOptions {
  int ransac_iterations = 96;
  // A point is an inlier when ||p - c| - r| <= min(max(inlier_distance, inlier_ratio * r),
  // 3 * inlier_distance).
  double inlier_distance = 0.005;
  double inlier_ratio = 0.1;
  std::size_t min_points = 10;  // fewer inliers: no fit
  double max_radius = 1e30;     // circles larger than this are rejected
  double max_center_offset = 1e30;  // centres farther than this from (0, 0) are rejected
  double min_coverage = 0.25;   // share of 16 angular sectors holding an inlier (0.25 = 90 deg)
  // A branch section is hollow: circles with more than this share (of the inlier count) of
  // points well inside (rho < r / 2) are rejected, and RANSAC scores inliers - 2 x interior.
  // This rejects large circles laid through several neighbouring twigs.
  double max_interior_share = 0.2;
  // Circles smaller than this x inlier_distance are unresolved by the points: rejected.
  double min_radius_over_threshold = 2.0;
  std::uint64_t seed = 1;
};

struct CircleFit {
  Eigen::Vector2d center = Eigen::Vector2d::Zero();
  double radius = 0.0;
  double residual = 0.0;   // mean |rho_i - r| over the inliers
  double coverage = 0.0;   // share of 16 angular sectors holding an inlier
  std::size_t inliers = 0;
  std::vector<float> inlier_distances;  // rho_i = |p_i - c| of the inliers
  std::vector<std::uint32_t> inlier_indices;  // their indices in the input, same order
};

// The circle through three points, or nullopt when they are (nearly) collinear.
std::optional<std::pair<Eigen::Vector2d, double>> circle_through(const Eigen::Vector2d& a, const Eigen::Vector2d& b,
                                                                 const Eigen::Vector2d& c);

// nullopt when too few points, no candidate satisfies the limits, or the arc is too short.
std::optional<CircleFit> fit_circle(const std::vector<Eigen::Vector2d>& points, const CircleFitOptions& options = {});

// The centre of a circle of known radius r through `points`: c minimising sum rho(|p_i - c| - r)
// with Huber's rho of width `huber` (2 parameters; the geometric fit of Chernov 2010 ch. 4 with
// r held). Where the points are a short arc their radius is unreliable but the arc still says
// where the surface is (issue #15). Gauss-Newton / iteratively reweighted from two starts, the
// given `start` and the circle of radius r tangent inside the arc's middle as seen from
// `arc_centre` (the free fit's centre); the one with the lower mean |rho_i - r| wins.
struct CentreFit {
  Eigen::Vector2d center = Eigen::Vector2d::Zero();
  double residual = 0.0;  // mean |rho_i - r| over all the points
};
std::optional<CentreFit> fit_circle_centre(const std::vector<Eigen::Vector2d>& points, double radius,
                                           const Eigen::Vector2d& start, const Eigen::Vector2d& arc_centre,
                                           double huber);

}  // namespace treerecon
