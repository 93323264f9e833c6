#include "treerecon/sdf/render.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "treerecon/core/error.h"

namespace treerecon {

Mask front_projection(const Volume& volume, int width, int height) {
  const auto& s = volume.source;
  if (width <= 0 || height <= 0 || volume.scale_m_per_px <= 0)
    throw InputError("volume", "the volume has no source image frame (scale_m_per_px, source size)");
  Mask m(width, height);
  const double k = volume.scale_m_per_px;
  const Aabb3d b = volume.bounds();
  // Only rows and columns inside the bounds can be hit.
  const int y_first = std::clamp(static_cast<int>(std::floor(s.root_row_px - b.max().y() / k)) - 1, 0, height);
  const int y_last = std::clamp(static_cast<int>(std::ceil(s.root_row_px - b.min().y() / k)) + 1, 0, height);
  const int x_first = std::clamp(static_cast<int>(std::floor(s.axis_px + b.min().x() / k)) - 1, 0, width);
  const int x_last = std::clamp(static_cast<int>(std::ceil(s.axis_px + b.max().x() / k)) + 1, 0, width);
  tbb::parallel_for(tbb::blocked_range<int>(y_first, y_last, 8), [&](const auto& r) {
    for (int y = r.begin(); y < r.end(); ++y)
      for (int x = x_first; x < x_last; ++x) {
        const Eigen::Vector3d p((x + 0.5 - s.axis_px) * k, (s.root_row_px - (y + 0.5)) * k, 0.0);
        if (volume.distance(p) < 0) m.set(x, y, true);
      }
  });
  return m;
}

Mask front_projection(const Volume& volume) { return front_projection(volume, volume.source.width, volume.source.height); }

namespace {

struct Ray {
  Eigen::Vector3d o, d;
};

bool clip(const Aabb3d& b, const Ray& r, double& t0, double& t1) {
  t0 = 0;
  t1 = 1e30;
  for (int i = 0; i < 3; ++i) {
    const double inv = 1.0 / r.d[i];
    double a = (b.min()[i] - r.o[i]) * inv, c = (b.max()[i] - r.o[i]) * inv;
    if (a > c) std::swap(a, c);
    t0 = std::max(t0, a);
    t1 = std::min(t1, c);
  }
  return t0 <= t1;
}

// Keinert et al. 2014, algorithm 2: over-relaxed steps omega * f; when consecutive unbounding
// spheres stop overlapping, step back and continue with omega = 1.
bool trace(const Volume& v, const Ray& ray, double t0, double t1, double pixel_radius, int max_steps, double& t_hit,
           std::size_t& steps) {
  double omega = 1.6, t = t0, prev_r = 0, step = 0;
  double cand_t = t0, cand_err = 1e30;
  bool hit = false;
  for (int i = 0; i < max_steps; ++i) {
    ++steps;
    const double f = v.distance(ray.o + t * ray.d);
    const double r = std::abs(f);
    const bool fail = omega > 1 && (r + prev_r) < step;
    if (fail) {
      step -= omega * step;
      omega = 1;
    } else {
      step = f * omega;
    }
    prev_r = r;
    const double err = r / t;
    if (!fail && err < cand_err) {
      cand_t = t;
      cand_err = err;
    }
    if (!fail && (err < pixel_radius || f < 0)) {
      hit = true;
      break;
    }
    if (t > t1) break;
    t += step;
  }
  t_hit = cand_t;
  return hit || cand_err < pixel_radius;
}

}  // namespace

RgbImage render_volume(const Volume& volume, const RenderOptions& opt, RenderStats* stats) {
  if (opt.width < 1 || opt.height < 1 || opt.width > 16384 || opt.height > 16384)
    throw InputError("render", "--size must be between 1x1 and 16384x16384");
  const auto start = std::chrono::steady_clock::now();
  const Aabb3d b = volume.bounds();
  const Eigen::Vector3d centre = b.center();
  const double radius = 0.5 * b.diagonal().norm();
  const double az = opt.azimuth_deg * M_PI / 180, el = opt.elevation_deg * M_PI / 180;
  const double fov = opt.fov_deg * M_PI / 180;
  const double dist = radius / std::sin(0.5 * fov) * 1.05;
  // Camera on a sphere around the centre; azimuth 0 = +Z (the photo's camera).
  const Eigen::Vector3d eye = centre + dist * Eigen::Vector3d(std::sin(az) * std::cos(el), std::sin(el), std::cos(az) * std::cos(el));
  const Eigen::Vector3d fwd = (centre - eye).normalized();
  Eigen::Vector3d right = fwd.cross(Eigen::Vector3d::UnitY());
  if (right.norm() < 1e-9) right = Eigen::Vector3d::UnitX();
  right.normalize();
  const Eigen::Vector3d up = right.cross(fwd);
  const double tan_half = std::tan(0.5 * fov);
  const double aspect = static_cast<double>(opt.width) / opt.height;
  const double pixel_radius = 2.0 * tan_half / opt.height * 0.5;
  const Aabb3d clip_box(b.min() - Eigen::Vector3d::Constant(1e-3 * radius), b.max() + Eigen::Vector3d::Constant(1e-3 * radius));
  const Eigen::Vector3d light = Eigen::Vector3d(0.5, 0.8, 0.6).normalized();

  RgbImage img;
  img.width = opt.width;
  img.height = opt.height;
  img.pixels.assign(static_cast<std::size_t>(opt.width) * static_cast<std::size_t>(opt.height) * 3, 0);
  std::atomic<std::size_t> hits{0}, steps{0};
  tbb::parallel_for(tbb::blocked_range<int>(0, opt.height, 4), [&](const auto& range) {
    std::size_t local_hits = 0, local_steps = 0;
    for (int py = range.begin(); py < range.end(); ++py)
      for (int px = 0; px < opt.width; ++px) {
        const double sx = (2.0 * (px + 0.5) / opt.width - 1.0) * tan_half * aspect;
        const double sy = (1.0 - 2.0 * (py + 0.5) / opt.height) * tan_half;
        const Ray ray{eye, (fwd + sx * right + sy * up).normalized()};
        std::uint8_t* out = &img.pixels[(static_cast<std::size_t>(py) * static_cast<std::size_t>(opt.width) + static_cast<std::size_t>(px)) * 3];
        // Background: a soft vertical gradient.
        const double g = 0.5 * (ray.d.y() + 1.0);
        double col[3] = {0.80 - 0.25 * g, 0.85 - 0.20 * g, 0.92 - 0.05 * g};
        double t0, t1, t;
        if (clip(clip_box, ray, t0, t1) && trace(volume, ray, std::max(t0, 1e-6), t1, pixel_radius, opt.max_steps, t, local_steps)) {
          ++local_hits;
          if (opt.shade) {
            const Eigen::Vector3d p = ray.o + t * ray.d;
            // Normal: tetrahedron of four samples (Quilez).
            const double e = std::max(1e-5, 0.5 * pixel_radius * t);
            const Eigen::Vector3d k0(1, -1, -1), k1(-1, -1, 1), k2(-1, 1, -1), k3(1, 1, 1);
            Eigen::Vector3d n = k0 * volume.distance(p + e * k0) + k1 * volume.distance(p + e * k1) +
                                k2 * volume.distance(p + e * k2) + k3 * volume.distance(p + e * k3);
            if (n.norm() > 0) n.normalize();
            // Ambient occlusion: five samples along the normal, decaying weights.
            double occ = 0, w = 1;
            const double span = 0.02 * radius;
            for (int i = 1; i <= 5; ++i) {
              const double h = span * i;
              occ += w * (h - volume.distance(p + h * n));
              w *= 0.6;
            }
            const double ao = std::clamp(1.0 - 1.5 * occ / span / 2.5, 0.0, 1.0);
            const double diff = std::max(0.0, n.dot(light));
            const double sky = 0.5 + 0.5 * n.y();
            const double base[3] = {0.42, 0.62, 0.30};
            for (int c = 0; c < 3; ++c) col[c] = base[c] * (0.25 * sky * ao + 0.85 * diff * (0.4 + 0.6 * ao));
            // The marker: a thin band at the top of the root.
            if (std::abs(p.y() - volume.marker_height) < 0.004 * radius) col[0] = 0.9, col[1] = 0.2, col[2] = 0.2;
          } else {
            col[0] = col[1] = col[2] = 1.0;
          }
        } else if (!opt.shade) {
          col[0] = col[1] = col[2] = 0.0;
        }
        for (int c = 0; c < 3; ++c) {
          // Gamma 2.2 for display.
          const double v = std::pow(std::clamp(col[c], 0.0, 1.0), 1.0 / 2.2);
          out[c] = static_cast<std::uint8_t>(std::lround(255.0 * v));
        }
      }
    hits += local_hits;
    steps += local_steps;
  });
  if (stats) {
    stats->rays = static_cast<std::size_t>(opt.width) * static_cast<std::size_t>(opt.height);
    stats->hits = hits;
    stats->steps = steps;
    stats->seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  }
  return img;
}

}  // namespace treerecon
