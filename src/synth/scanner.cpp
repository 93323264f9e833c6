#include "treerecon/synth/scanner.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "treerecon/core/error.h"
#include "treerecon/core/random.h"
#include "treerecon/eval/camera.h"

namespace treerecon::synth {

double NoiseModel::sigma(double z) const {
  if (kind == NoiseKind::Kinect) {
    const double d = z - 0.4;
    return 0.0012 + 0.0019 * d * d;  // Nguyen et al. 2012, eq. for the axial noise
  }
  return sigma_m;
}

std::string NoiseModel::name() const {
  if (kind == NoiseKind::Kinect) return "kinect";
  if (kind == NoiseKind::Tls) return "tls";
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", sigma_m);
  return buf;
}

NoiseModel kinect_noise() {
  NoiseModel n;
  n.kind = NoiseKind::Kinect;
  n.sigma_m = 0;
  n.min_range = 0.4;
  n.max_range = 8.0;
  n.dropout = 0.03;
  n.grazing_start_deg = 60.0;
  return n;
}

NoiseModel tls_noise() {
  NoiseModel n;
  n.kind = NoiseKind::Tls;
  n.sigma_m = 0.002;
  n.min_range = 0.5;
  n.max_range = 100.0;
  n.dropout = 0.01;
  n.grazing_start_deg = 75.0;
  return n;
}

NoiseModel fixed_noise(double sigma_m) {
  NoiseModel n;
  n.kind = NoiseKind::Fixed;
  n.sigma_m = sigma_m;
  n.min_range = 0.0;
  n.max_range = 1000.0;
  n.dropout = 0.01;
  n.grazing_start_deg = 75.0;
  return n;
}

NoiseModel parse_noise(const std::string& text) {
  if (text == "kinect") return kinect_noise();
  if (text == "tls") return tls_noise();
  std::size_t used = 0;
  double v = -1;
  try {
    v = std::stod(text, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used == 0 || used != text.size() || !std::isfinite(v) || v < 0 || v > 1.0) {
    throw InputError("--noise", "'" + text + "' is not kinect, tls or a sigma in metres (0..1)");
  }
  return fixed_noise(v);
}

std::vector<ScanView> ring_views(const Aabb3d& tree, int count, const NoiseModel& noise) {
  std::vector<ScanView> views;
  if (count <= 0 || tree.isEmpty()) return views;
  const Eigen::Vector3d c = tree.center();
  const double half_diag = 0.5 * std::hypot(tree.sizes().x(), tree.sizes().y());
  const double h = tree.max().z() - tree.min().z();
  const double standoff = noise.kind == NoiseKind::Kinect ? 1.0 : 4.0;
  const double dist = half_diag + standoff;
  for (int k = 0; k < count; ++k) {
    const double a = -M_PI / 2 + 2 * M_PI * k / count;  // k = 0: in front, at -Y
    ScanView v;
    const double z = tree.min().z() + (k % 2 == 0 ? std::min(1.5, 0.5 * h) : 0.75 * h);
    v.position = Eigen::Vector3d(c.x() + dist * std::cos(a), c.y() + dist * std::sin(a), z);
    v.target = c;
    views.push_back(v);
  }
  return views;
}

namespace {

// splitmix64 finaliser: decorrelates (seed, view, ray) into a generator seed.
std::uint64_t mix(std::uint64_t x) {
  x += 0x9e3779b97f4a7c15ull;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
  return x ^ (x >> 31);
}

}  // namespace

double surface_reflectance(Surface s) {
  switch (s) {
    case Surface::Bark: return 0.55;
    case Surface::Leaves: return 0.35;
    case Surface::Ground: return 0.25;
    default: return 0.0;
  }
}

SimulatedScan simulate_scan(const RayCaster& caster, const ScanView& view, const Aabb3d& frame_box,
                            const NoiseModel& noise, int columns, int rows, std::uint64_t seed,
                            std::uint64_t view_index) {
  if (columns < 1 || rows < 1) throw InputError("scan", "the ray grid needs at least 1 x 1 rays");
  SimulatedScan out;
  out.view = view;
  out.columns = columns;
  out.rows = rows;
  // The grid's camera: level (up = +Z), looking at the target; the field of view is the
  // smallest symmetric one that holds every corner of the box.
  const PinholeCamera cam0 = PinholeCamera::look_at(view.position, view.target, Eigen::Vector3d::UnitZ(), 60.0, columns, rows);
  double tx = 1e-3, ty = 1e-3;
  for (int k = 0; k < 8; ++k) {
    const Eigen::Vector3d corner((k & 1) ? frame_box.max().x() : frame_box.min().x(),
                                 (k & 2) ? frame_box.max().y() : frame_box.min().y(),
                                 (k & 4) ? frame_box.max().z() : frame_box.min().z());
    const Eigen::Vector3d pc = cam0.to_camera(corner);
    if (pc.z() <= 1e-3) {
      tx = ty = std::tan(80.0 * M_PI / 180.0);  // the sensor sits inside the box: a wide view
      break;
    }
    tx = std::max(tx, std::abs(pc.x() / pc.z()));
    ty = std::max(ty, std::abs(pc.y() / pc.z()));
  }
  tx = std::min(tx, std::tan(80.0 * M_PI / 180.0));
  ty = std::min(ty, std::tan(80.0 * M_PI / 180.0));
  out.fov_x_deg = 2 * std::atan(tx) * 180.0 / M_PI;
  out.fov_y_deg = 2 * std::atan(ty) * 180.0 / M_PI;
  PinholeCamera cam = cam0;
  cam.fx = 0.5 * columns / tx;
  cam.fy = 0.5 * rows / ty;

  const std::size_t n = static_cast<std::size_t>(columns) * static_cast<std::size_t>(rows);
  std::vector<CastRay> rays(n);
  const Eigen::Vector3d fwd = cam.forward();
  for (int r = 0; r < rows; ++r) {
    for (int c = 0; c < columns; ++c) {
      CastRay& ray = rays[static_cast<std::size_t>(r) * static_cast<std::size_t>(columns) + static_cast<std::size_t>(c)];
      ray.origin = view.position;
      ray.direction = cam.ray_direction(c + 0.5, r + 0.5);
    }
  }
  std::vector<CastHit> hits;
  caster.intersect(rays, hits);

  out.rays = n;
  PointCloud& cloud = out.cloud;
  cloud.reserve(n / 4);
  const double cos_start = std::cos(noise.grazing_start_deg * M_PI / 180.0);
  const std::uint64_t base = mix(seed ^ mix(view_index + 0x5ca1ab1eull));
  for (std::size_t i = 0; i < n; ++i) {
    const CastHit& h = hits[i];
    if (!h.hit()) {
      ++out.misses;
      continue;
    }
    const Eigen::Vector3d& d = rays[i].direction;
    const double along = d.dot(fwd);  // cos of the angle to the optical axis
    const bool depth_axis = noise.kind == NoiseKind::Kinect;
    const double z = depth_axis ? h.t * along : h.t;
    if (z < noise.min_range || z > noise.max_range) {
      ++out.out_of_range;
      continue;
    }
    Rng rng(mix(base ^ i));
    const double cos_inc = std::abs(h.normal.dot(d));
    double p_drop = noise.dropout;
    if (cos_inc < cos_start) {
      const double s = 1.0 - cos_inc / cos_start;  // 0 at the start angle, 1 at 90 degrees
      p_drop += (1.0 - p_drop) * s * s * (3.0 - 2.0 * s);
    }
    if (rng.uniform() < p_drop) {
      ++out.dropped;
      continue;
    }
    const double zn = z + rng.normal(0.0, noise.sigma(z));
    const double t = depth_axis ? zn / along : zn;
    cloud.add_world(view.position + d * t);
    cloud.intensity().push_back(static_cast<float>(surface_reflectance(h.surface) * cos_inc));
    if (h.surface == Surface::Bark) ++out.bark_points;
    else if (h.surface == Surface::Leaves) ++out.leaf_points;
    else ++out.ground_points;
  }
  return out;
}

}  // namespace treerecon::synth
