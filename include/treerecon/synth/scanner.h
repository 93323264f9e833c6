#pragma once
// Simulated depth scans: rays from a sensor position on a pinhole grid fitted around the tree,
// closest hits (occlusion by bark, optional leaves and the ground), then the sensor's error
// model applied to each return:
//   kinect  axial noise sigma_z = 0.0012 + 0.0019 (z - 0.4)^2 m along the depth z
//           (Nguyen, Izadi and Lovell 2012, "Modeling Kinect sensor noise for improved 3D
//           reconstruction and tracking", 3DIMPVT), depth range 0.4..8 m;
//   tls     terrestrial laser scanner: range noise sigma = 2 mm along the ray, range 0.5..100 m;
//   fixed   a fixed sigma (m) along the ray, range 0..1000 m.
// Dropouts: a return is lost with probability `dropout`, rising smoothly to 1 as the
// incidence angle goes from `grazing_start_deg` to 90 degrees (grazing returns are weak).
// Every random draw comes from a generator seeded by (seed, ray index), so a scan is the same
// bytes for a seed whatever the number of threads.
#include <cstdint>
#include <string>
#include <vector>

#include "treerecon/core/point_cloud.h"
#include "treerecon/synth/ray_caster.h"

namespace treerecon::synth {

enum class NoiseKind : std::uint8_t { Kinect, Tls, Fixed };

struct NoiseModel {
  NoiseKind kind = NoiseKind::Tls;
  double sigma_m = 0.002;   // Tls and Fixed: standard deviation along the ray (m)
  double min_range = 0.5;   // m (Kinect: along the depth axis)
  double max_range = 100.0;
  double dropout = 0.01;    // base probability that a return is lost
  double grazing_start_deg = 70.0;

  // Standard deviation (m) at depth or range `z`.
  double sigma(double z) const;
  std::string name() const;  // "kinect", "tls" or the sigma in metres ("0.01")
};

NoiseModel kinect_noise();
NoiseModel tls_noise();
NoiseModel fixed_noise(double sigma_m);
// "kinect", "tls" or SIGMA_M (a number >= 0, metres). Throws InputError("--noise", ...).
NoiseModel parse_noise(const std::string& text);

struct ScanView {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();  // sensor, world
  Eigen::Vector3d target = Eigen::Vector3d::Zero();    // centre of view
};

// `count` sensor positions on a ring around the tree (Z-up; `tree` its bounds): azimuths
// evenly spaced starting at the front (-Y), distance from the axis = half the box's
// horizontal diagonal + standoff (Kinect 1 m, others 4 m), heights alternating between
// min(1.5 m, half the tree height) and three quarters of the tree height.
std::vector<ScanView> ring_views(const Aabb3d& tree, int count, const NoiseModel& noise);

struct SimulatedScan {
  PointCloud cloud;             // world coordinates; intensity = simulated reflectance 0..1
  ScanView view;
  double fov_x_deg = 0, fov_y_deg = 0;
  int columns = 0, rows = 0;
  std::size_t rays = 0, misses = 0, out_of_range = 0, dropped = 0;
  std::size_t bark_points = 0, leaf_points = 0, ground_points = 0;
};

// The simulated return strength of a surface at normal incidence (0..1; times the cosine of
// the incidence angle for a return): one table for the tree scans and the plot scans.
double surface_reflectance(Surface s);

// Casts columns x rows rays on a pinhole grid whose field of view just covers `frame_box`
// seen from the view (so no ray is wasted on empty sky), in row-major order; returns are
// kept in ray order. `seed` and `view_index` select the noise draws.
SimulatedScan simulate_scan(const RayCaster& caster, const ScanView& view, const Aabb3d& frame_box,
                            const NoiseModel& noise, int columns, int rows, std::uint64_t seed,
                            std::uint64_t view_index = 0);

}  // namespace treerecon::synth
