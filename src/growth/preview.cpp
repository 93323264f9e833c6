#include "treerecon/growth/preview.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

#include "treerecon/core/png.h"
#include "treerecon/core/error.h"
#include "treerecon/core/file.h"

namespace treerecon {

namespace {

// Alpha of a material's texture at uv (nearest texel); 255 without a texture.
struct AlphaTexture {
  png::Rgba image;
  bool test = false;
  std::uint8_t cutoff = 128;
  std::uint8_t alpha(float u, float v) const {
    if (image.width == 0) return 255;
    const int x = std::clamp(static_cast<int>(u * static_cast<float>(image.width)), 0, image.width - 1);
    const int y = std::clamp(static_cast<int>(v * static_cast<float>(image.height)), 0, image.height - 1);
    return image.pixels[(static_cast<std::size_t>(y) * static_cast<std::size_t>(image.width) + static_cast<std::size_t>(x)) * 4 + 3];
  }
  const std::uint8_t* texel(float u, float v) const {
    const int x = std::clamp(static_cast<int>(u * static_cast<float>(image.width)), 0, image.width - 1);
    const int y = std::clamp(static_cast<int>(v * static_cast<float>(image.height)), 0, image.height - 1);
    return &image.pixels[(static_cast<std::size_t>(y) * static_cast<std::size_t>(image.width) + static_cast<std::size_t>(x)) * 4];
  }
};

std::vector<AlphaTexture> material_textures(const Mesh& mesh) {
  std::vector<AlphaTexture> t(std::max<std::size_t>(mesh.materials.size(), 1));
  for (std::size_t i = 0; i < mesh.materials.size(); ++i) {
    const Material& m = mesh.materials[i];
    if (!m.base_color_png.empty()) t[i].image = png::decode_rgba(m.base_color_png);
    t[i].test = m.alpha == Material::Alpha::Mask && t[i].image.width > 0;
    t[i].cutoff = static_cast<std::uint8_t>(std::clamp(m.alpha_cutoff * 255.0f, 0.0f, 255.0f));
  }
  return t;
}

// Calls fn(x, y, w0, w1, w2) for every pixel whose centre lies in the screen triangle
// (barycentric weights of a, b, c). Either winding. Plain doubles: this is the hot loop.
template <class Fn>
void raster_triangle(const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Eigen::Vector2d& c, int width,
                     int height, Fn&& fn) {
  const double ax = a.x(), ay = a.y(), bx = b.x(), by = b.y(), cx = c.x(), cy = c.y();
  const double area = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax);
  if (std::abs(area) < 1e-12) return;
  const int x0 = std::max(0, static_cast<int>(std::floor(std::min({ax, bx, cx}))));
  const int x1 = std::min(width - 1, static_cast<int>(std::ceil(std::max({ax, bx, cx}))));
  const int y0 = std::max(0, static_cast<int>(std::floor(std::min({ay, by, cy}))));
  const int y1 = std::min(height - 1, static_cast<int>(std::ceil(std::max({ay, by, cy}))));
  const double inv = 1.0 / area;
  for (int y = y0; y <= y1; ++y) {
    const double py = y + 0.5;
    for (int x = x0; x <= x1; ++x) {
      const double px = x + 0.5;
      const double w0 = ((bx - px) * (cy - py) - (by - py) * (cx - px)) * inv;
      if (w0 < 0) continue;
      const double w1 = ((cx - px) * (ay - py) - (cy - py) * (ax - px)) * inv;
      if (w1 < 0) continue;
      const double w2 = 1.0 - w0 - w1;
      if (w2 < 0) continue;
      fn(x, y, w0, w1, w2);
    }
  }
}

// Calls fn(y, x_first, x_last) for every row whose pixel centres (x + 0.5, y + 0.5) inside the
// screen triangle form a non-empty run: the row line cut with the three edges.
template <class Fn>
void raster_spans(const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Eigen::Vector2d& c, int width, int height,
                  Fn&& fn) {
  const double area = (b.x() - a.x()) * (c.y() - a.y()) - (b.y() - a.y()) * (c.x() - a.x());
  if (!(std::abs(area) >= 1e-12)) return;  // degenerate, or NaN
  // Clamped as doubles first: a vertex far off screen must not overflow the int conversion.
  const auto row = [height](double v) { return static_cast<int>(std::clamp(v, -1.0, static_cast<double>(height))); };
  const int y0 = std::max(0, row(std::ceil(std::min({a.y(), b.y(), c.y()}) - 0.5)));
  const int y1 = std::min(height - 1, row(std::floor(std::max({a.y(), b.y(), c.y()}) - 0.5)));
  const Eigen::Vector2d* e[3][2] = {{&a, &b}, {&b, &c}, {&c, &a}};
  for (int y = y0; y <= y1; ++y) {
    const double py = y + 0.5;
    double lo = std::numeric_limits<double>::infinity(), hi = -lo;
    for (const auto& edge : e) {
      const Eigen::Vector2d& p = *edge[0];
      const Eigen::Vector2d& q = *edge[1];
      if ((py < std::min(p.y(), q.y())) || (py > std::max(p.y(), q.y()))) continue;
      const double dy = q.y() - p.y();
      if (dy == 0) {
        lo = std::min({lo, p.x(), q.x()});
        hi = std::max({hi, p.x(), q.x()});
      } else {
        const double x = p.x() + (py - p.y()) / dy * (q.x() - p.x());
        lo = std::min(lo, x);
        hi = std::max(hi, x);
      }
    }
    if (!(lo <= hi)) continue;
    const double w = static_cast<double>(width);
    const int xa = std::max(0, static_cast<int>(std::clamp(std::ceil(lo - 0.5), -1.0, w)));
    const int xb = std::min(width - 1, static_cast<int>(std::clamp(std::floor(hi - 0.5), -1.0, w)));
    if (xa <= xb) fn(y, xa, xb);
  }
}

// Barycentric weights of (px, py) in the screen triangle a, b, c.
inline void barycentric(const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Eigen::Vector2d& c, double px,
                        double py, double& w0, double& w1, double& w2) {
  const double inv = 1.0 / ((b.x() - a.x()) * (c.y() - a.y()) - (b.y() - a.y()) * (c.x() - a.x()));
  w0 = ((b.x() - px) * (c.y() - py) - (b.y() - py) * (c.x() - px)) * inv;
  w1 = ((c.x() - px) * (a.y() - py) - (c.y() - py) * (a.x() - px)) * inv;
  w2 = 1.0 - w0 - w1;
}

struct FrontMap {
  ViewBox box;
  int width, height;
  Eigen::Vector2d operator()(const Eigen::Vector3d& p) const {
    return {(p.x() - box.x_min) / (box.x_max - box.x_min) * width,
            (box.y_max - p.y()) / (box.y_max - box.y_min) * height};
  }
};

void check_size(int width, int height) {
  if (width <= 0 || height <= 0 || width > 16384 || height > 16384) {
    throw InputError("silhouette", "raster size " + std::to_string(width) + "x" + std::to_string(height) +
                                       " is outside 1..16384");
  }
}

double to_srgb(double linear) { return std::pow(std::clamp(linear, 0.0, 1.0), 1.0 / 2.2); }

}  // namespace

std::vector<std::uint8_t> rasterize_front_silhouette(const Mesh& mesh, const ViewBox& box, int width, int height) {
  check_size(width, height);
  std::vector<std::uint8_t> mask(static_cast<std::size_t>(width) * static_cast<std::size_t>(height), 0);
  const FrontMap map{box, width, height};
  const auto tex = material_textures(mesh);
  const bool has_uv = mesh.uvs.size() == mesh.positions.size();
  std::vector<Eigen::Vector2d> scr(mesh.positions.size());
  for (std::size_t i = 0; i < scr.size(); ++i) scr[i] = map(mesh.origin + mesh.positions[i].cast<double>());
  for (const Submesh& g : mesh.groups()) {
    const AlphaTexture& t = tex[std::min<std::size_t>(g.material, tex.size() - 1)];
    const bool test = t.test && has_uv;
    const auto end = static_cast<std::uint32_t>(
        std::min<std::size_t>(std::size_t{g.first_index} + g.index_count, mesh.indices.size()));
    for (std::uint32_t k = g.first_index; k + 3 <= end; k += 3) {
      const std::uint32_t i0 = mesh.indices[k], i1 = mesh.indices[k + 1], i2 = mesh.indices[k + 2];
      // Row spans instead of the bounding box: bark tubes are long thin slivers whose boxes are
      // mostly empty, and pixels already covered skip the alpha lookup (5x faster on a 420 k
      // triangle tree at 1024^2, same pixels up to ties on edges).
      raster_spans(scr[i0], scr[i1], scr[i2], width, height, [&](int y, int xa, int xb) {
        std::uint8_t* row = &mask[static_cast<std::size_t>(y) * static_cast<std::size_t>(width)];
        for (int x = xa; x <= xb; ++x) {
          if (row[x]) continue;
          if (test) {
            double w0 = 0, w1 = 0, w2 = 0;
            barycentric(scr[i0], scr[i1], scr[i2], x + 0.5, y + 0.5, w0, w1, w2);
            const auto& u0 = mesh.uvs[i0];
            const auto& u1 = mesh.uvs[i1];
            const auto& u2 = mesh.uvs[i2];
            const auto u = static_cast<float>(w0 * u0.x() + w1 * u1.x() + w2 * u2.x());
            const auto v = static_cast<float>(w0 * u0.y() + w1 * u1.y() + w2 * u2.y());
            if (t.alpha(u, v) < t.cutoff) continue;
          }
          row[x] = 255;
        }
      });
    }
  }
  return mask;
}

void rasterize_skeleton_front_silhouette(const Skeleton& skeleton, const ViewBox& box, int width, int height,
                                         std::vector<std::uint8_t>& mask) {
  check_size(width, height);
  mask.resize(static_cast<std::size_t>(width) * static_cast<std::size_t>(height), 0);
  const FrontMap map{box, width, height};
  const double px = (box.x_max - box.x_min) / width;  // metres per pixel (x)
  for (const auto& nd : skeleton.nodes()) {
    if (nd.parent < 0) continue;
    const Eigen::Vector2d a = map(skeleton.node(nd.parent).position);
    const Eigen::Vector2d b = map(nd.position);
    const double r = nd.radius / px;
    const int x0 = std::max(0, static_cast<int>(std::floor(std::min(a.x(), b.x()) - r)));
    const int x1 = std::min(width - 1, static_cast<int>(std::ceil(std::max(a.x(), b.x()) + r)));
    const int y0 = std::max(0, static_cast<int>(std::floor(std::min(a.y(), b.y()) - r)));
    const int y1 = std::min(height - 1, static_cast<int>(std::ceil(std::max(a.y(), b.y()) + r)));
    const double ax = a.x(), ay = a.y(), abx = b.x() - a.x(), aby = b.y() - a.y();
    const double len2 = abx * abx + aby * aby;
    const double r2 = r * r;
    for (int y = y0; y <= y1; ++y) {
      for (int x = x0; x <= x1; ++x) {
        const double dx = x + 0.5 - ax, dy = y + 0.5 - ay;
        const double t = len2 > 0 ? std::clamp((dx * abx + dy * aby) / len2, 0.0, 1.0) : 0.0;
        const double ex = dx - t * abx, ey = dy - t * aby;
        if (ex * ex + ey * ey <= r2) {
          mask[static_cast<std::size_t>(y) * static_cast<std::size_t>(width) + static_cast<std::size_t>(x)] = 255;
        }
      }
    }
  }
}

std::vector<std::uint8_t> volume_front_silhouette(const std::function<double(const Eigen::Vector3d&)>& distance,
                                                  const Aabb3d& bounds, const ViewBox& box, int width, int height) {
  check_size(width, height);
  std::vector<std::uint8_t> mask(static_cast<std::size_t>(width) * static_cast<std::size_t>(height), 0);
  if (bounds.isEmpty()) return mask;
  const double z0 = bounds.min().z(), z1 = bounds.max().z();
  const double step_min = std::max(1e-4, 1e-3 * bounds.sizes().maxCoeff());
  for (int y = 0; y < height; ++y) {
    const double wy = box.y_max - (y + 0.5) * (box.y_max - box.y_min) / height;
    for (int x = 0; x < width; ++x) {
      const double wx = box.x_min + (x + 0.5) * (box.x_max - box.x_min) / width;
      for (double z = z0; z <= z1;) {
        const double d = distance(Eigen::Vector3d(wx, wy, z));
        if (d < 0) {
          mask[static_cast<std::size_t>(y) * static_cast<std::size_t>(width) + static_cast<std::size_t>(x)] = 255;
          break;
        }
        z += std::max(d, step_min);  // sphere tracing: no surface within d
      }
    }
  }
  return mask;
}

double silhouette_iou(const std::vector<std::uint8_t>& a, const std::vector<std::uint8_t>& b) {
  if (a.size() != b.size()) throw InternalError("silhouette_iou", "masks differ in size");
  std::size_t inter = 0, uni = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    inter += (a[i] && b[i]) ? 1 : 0;
    uni += (a[i] || b[i]) ? 1 : 0;
  }
  return uni ? static_cast<double>(inter) / static_cast<double>(uni) : 1.0;
}

std::vector<std::uint8_t> render_preview_rgb(const Mesh& mesh, const PreviewOptions& o) {
  const int s = std::clamp(o.view_size, 16, 4096);
  const int w = 2 * s;
  std::vector<std::uint8_t> rgb(static_cast<std::size_t>(w) * static_cast<std::size_t>(s) * 3);
  for (int y = 0; y < s; ++y) {
    // A faint vertical gradient reads as sky.
    const double t = static_cast<double>(y) / s;
    for (int x = 0; x < w; ++x) {
      for (int k = 0; k < 3; ++k) {
        rgb[(static_cast<std::size_t>(y) * static_cast<std::size_t>(w) + static_cast<std::size_t>(x)) * 3 + static_cast<std::size_t>(k)] =
            static_cast<std::uint8_t>(std::lround(o.background[static_cast<std::size_t>(k)] * (0.92 + 0.08 * t)));
      }
    }
  }
  if (mesh.positions.empty() || mesh.indices.empty()) return rgb;
  const auto tex = material_textures(mesh);
  const bool has_uv = mesh.uvs.size() == mesh.positions.size();
  const bool has_n = mesh.normals.size() == mesh.positions.size();
  const bool has_c = mesh.colors.size() == mesh.positions.size();
  const Eigen::Vector3d sun = Eigen::Vector3d(0.45, 0.8, 0.4).normalized();
  const Aabb3f bf = mesh.bounds();
  const Eigen::Vector3d centre = bf.center().cast<double>();

  const double yaw = o.three_quarter_yaw_deg * std::numbers::pi / 180, pitch = o.three_quarter_pitch_deg * std::numbers::pi / 180;
  const std::array<Eigen::Matrix3d, 2> views{
      Eigen::Matrix3d::Identity(),
      (Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitX()) * Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitY())).toRotationMatrix()};

  std::vector<float> depth(static_cast<std::size_t>(s) * static_cast<std::size_t>(s));
  for (int v = 0; v < 2; ++v) {
    const Eigen::Matrix3d& r = views[static_cast<std::size_t>(v)];
    std::vector<Eigen::Vector3d> q(mesh.positions.size());
    Eigen::AlignedBox2d box;
    for (std::size_t i = 0; i < q.size(); ++i) {
      q[i] = r * (mesh.positions[i].cast<double>() - centre);
      box.extend(q[i].head<2>());
    }
    const double ext = std::max(box.sizes().maxCoeff(), 1e-9);
    const double scale = 0.9 * s / ext;
    const Eigen::Vector2d mid = box.center();
    std::vector<Eigen::Vector2d> scr(q.size());
    for (std::size_t i = 0; i < q.size(); ++i) {
      scr[i] = {s * 0.5 + (q[i].x() - mid.x()) * scale, s * 0.5 - (q[i].y() - mid.y()) * scale};
    }
    std::fill(depth.begin(), depth.end(), -std::numeric_limits<float>::infinity());
    const Eigen::Vector3d view_dir = r.transpose() * Eigen::Vector3d(0, 0, 1);  // toward the camera, world frame
    for (const Submesh& g : mesh.groups()) {
      const std::size_t mi = std::min<std::size_t>(g.material, tex.size() - 1);
      const AlphaTexture& t = tex[mi];
      std::array<double, 3> base{0.55, 0.5, 0.45};
      if (mi < mesh.materials.size()) {
        for (int k = 0; k < 3; ++k) base[static_cast<std::size_t>(k)] = to_srgb(mesh.materials[mi].base_color[static_cast<std::size_t>(k)]);
      }
      const std::uint32_t end = std::min<std::uint32_t>(g.first_index + g.index_count, static_cast<std::uint32_t>(mesh.indices.size()));
      for (std::uint32_t k = g.first_index; k + 3 <= end; k += 3) {
        const std::uint32_t i0 = mesh.indices[k], i1 = mesh.indices[k + 1], i2 = mesh.indices[k + 2];
        const Eigen::Vector3d p0 = mesh.positions[i0].cast<double>(), p1 = mesh.positions[i1].cast<double>(),
                              p2 = mesh.positions[i2].cast<double>();
        Eigen::Vector3d fn = (p1 - p0).cross(p2 - p0);
        if (fn.norm() < 1e-20) continue;
        fn.normalize();
        raster_triangle(scr[i0], scr[i1], scr[i2], s, s, [&](int x, int y, double w0, double w1, double w2) {
          const float z = static_cast<float>(w0 * q[i0].z() + w1 * q[i1].z() + w2 * q[i2].z());
          float& zb = depth[static_cast<std::size_t>(y) * static_cast<std::size_t>(s) + static_cast<std::size_t>(x)];
          if (z <= zb) return;
          std::array<double, 3> c = base;
          if (has_uv && t.image.width > 0) {
            const Eigen::Vector2f uv = mesh.uvs[i0] * static_cast<float>(w0) + mesh.uvs[i1] * static_cast<float>(w1) +
                                       mesh.uvs[i2] * static_cast<float>(w2);
            const std::uint8_t* px = t.texel(uv.x(), uv.y());
            if (t.test && px[3] < t.cutoff) return;
            for (int ch = 0; ch < 3; ++ch) c[static_cast<std::size_t>(ch)] *= px[ch] / 255.0;
          }
          if (has_c) {
            for (int ch = 0; ch < 3; ++ch) {
              c[static_cast<std::size_t>(ch)] *= (w0 * mesh.colors[i0][static_cast<std::size_t>(ch)] + w1 * mesh.colors[i1][static_cast<std::size_t>(ch)] +
                                                  w2 * mesh.colors[i2][static_cast<std::size_t>(ch)]) / 255.0;
            }
          }
          Eigen::Vector3d n = fn;
          if (has_n) {
            const Eigen::Vector3d vn = w0 * mesh.normals[i0].cast<double>() + w1 * mesh.normals[i1].cast<double>() +
                                       w2 * mesh.normals[i2].cast<double>();
            if (vn.norm() > 1e-9) n = vn.normalized();
          }
          if (n.dot(view_dir) < 0) n = -n;  // light the side we see (leaves are double-sided)
          const double lambert = 0.38 + 0.62 * std::max(0.0, n.dot(sun));
          zb = z;
          auto* out = &rgb[(static_cast<std::size_t>(y) * static_cast<std::size_t>(w) + static_cast<std::size_t>(x + v * s)) * 3];
          for (int ch = 0; ch < 3; ++ch) {
            out[ch] = static_cast<std::uint8_t>(std::clamp(std::lround(255.0 * c[static_cast<std::size_t>(ch)] * lambert), 0L, 255L));
          }
        });
      }
    }
  }
  return rgb;
}

std::vector<std::uint8_t> render_preview_png(const Mesh& mesh, const PreviewOptions& options) {
  const auto rgb = render_preview_rgb(mesh, options);
  const int s = std::clamp(options.view_size, 16, 4096);
  return png::encode(rgb.data(), 2 * s, s, 3);
}

void write_preview(const std::string& path, const Mesh& mesh, const PreviewOptions& options) {
  const auto png = render_preview_png(mesh, options);
  write_file_atomically(path, [&](std::ostream& out) {
    out.write(reinterpret_cast<const char*>(png.data()), static_cast<std::streamsize>(png.size()));
  });
}

}  // namespace treerecon
