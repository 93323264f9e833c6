#include "treerecon/eval/camera.h"

#include <algorithm>
#include <cmath>

#include "treerecon/core/error.h"

namespace treerecon {

PinholeCamera PinholeCamera::look_at(const Eigen::Vector3d& position, const Eigen::Vector3d& target,
                                     const Eigen::Vector3d& up, double fov_y_deg, int width, int height) {
  PinholeCamera c;
  c.width = width;
  c.height = height;
  c.position = position;
  const Eigen::Vector3d f = (target - position).normalized();
  Eigen::Vector3d r = f.cross(up);
  if (r.norm() < 1e-9) r = f.unitOrthogonal();
  r.normalize();
  const Eigen::Vector3d d = f.cross(r);  // image down
  c.rotation.row(0) = r.transpose();
  c.rotation.row(1) = d.transpose();
  c.rotation.row(2) = f.transpose();
  const double fov = fov_y_deg * M_PI / 180.0;
  c.fy = 0.5 * height / std::tan(0.5 * fov);
  c.fx = c.fy;
  c.cx = 0.5 * width;
  c.cy = 0.5 * height;
  return c;
}

Eigen::Vector3d PinholeCamera::ray_direction(double u, double v) const {
  const Eigen::Vector3d dc((u - cx) / fx, (v - cy) / fy, 1.0);
  return (rotation.transpose() * dc).normalized();
}

nlohmann::json PinholeCamera::to_json() const {
  nlohmann::json j;
  j["model"] = "pinhole";
  j["width"] = width;
  j["height"] = height;
  j["fx"] = fx;
  j["fy"] = fy;
  j["cx"] = cx;
  j["cy"] = cy;
  j["position"] = {position.x(), position.y(), position.z()};
  nlohmann::json rows = nlohmann::json::array();
  for (int i = 0; i < 3; ++i) rows.push_back({rotation(i, 0), rotation(i, 1), rotation(i, 2)});
  j["rotation"] = rows;
  return j;
}

namespace {

double number_at(const nlohmann::json& j, const std::string& key, const std::string& source) {
  if (!j.contains(key)) throw InputError(source, key + ": missing");
  if (!j[key].is_number()) throw InputError(source, key + ": not a number");
  const double v = j[key].get<double>();
  if (!std::isfinite(v)) throw InputError(source, key + ": not finite");
  return v;
}

Eigen::Vector3d vector_at(const nlohmann::json& j, const std::string& where, const std::string& source) {
  if (!j.is_array() || j.size() != 3) throw InputError(source, where + ": not an array of 3 numbers");
  Eigen::Vector3d v;
  for (int k = 0; k < 3; ++k) {
    if (!j[static_cast<std::size_t>(k)].is_number()) throw InputError(source, where + ": not an array of 3 numbers");
    v[k] = j[static_cast<std::size_t>(k)].get<double>();
    if (!std::isfinite(v[k])) throw InputError(source, where + ": not finite");
  }
  return v;
}

}  // namespace

PinholeCamera PinholeCamera::from_json(const nlohmann::json& j, const std::string& source) {
  if (!j.is_object()) throw InputError(source, "camera: not a JSON object");
  if (j.value("model", std::string()) != "pinhole") throw InputError(source, "model: must be \"pinhole\"");
  PinholeCamera c;
  const double w = number_at(j, "width", source), h = number_at(j, "height", source);
  if (w < 1 || h < 1 || w > 16384 || h > 16384 || w != std::floor(w) || h != std::floor(h)) {
    throw InputError(source, "width/height: must be whole numbers in 1..16384");
  }
  c.width = static_cast<int>(w);
  c.height = static_cast<int>(h);
  c.fx = number_at(j, "fx", source);
  c.fy = number_at(j, "fy", source);
  c.cx = number_at(j, "cx", source);
  c.cy = number_at(j, "cy", source);
  if (c.fx <= 0 || c.fy <= 0) throw InputError(source, "fx/fy: must be positive");
  if (!j.contains("position")) throw InputError(source, "position: missing");
  c.position = vector_at(j["position"], "position", source);
  if (!j.contains("rotation") || !j["rotation"].is_array() || j["rotation"].size() != 3) {
    throw InputError(source, "rotation: must be 3 rows of 3 numbers");
  }
  for (std::size_t i = 0; i < 3; ++i) {
    c.rotation.row(static_cast<int>(i)) = vector_at(j["rotation"][i], "rotation[" + std::to_string(i) + "]", source).transpose();
  }
  if ((c.rotation * c.rotation.transpose() - Eigen::Matrix3d::Identity()).norm() > 1e-6) {
    throw InputError(source, "rotation: not orthonormal");
  }
  return c;
}

Mask rasterize_silhouette(const std::vector<Mesh>& meshes, const PinholeCamera& camera) {
  Mask mask(camera.width, camera.height);
  constexpr double near = 1e-3;
  for (const Mesh& m : meshes) {
    std::vector<Eigen::Vector2d> px(m.positions.size());
    std::vector<char> ok(m.positions.size(), 0);
    for (std::size_t i = 0; i < m.positions.size(); ++i) {
      const Eigen::Vector3d pc = camera.to_camera(m.origin + m.positions[i].cast<double>());
      if (pc.z() < near) continue;
      ok[i] = 1;
      px[i] = {camera.fx * pc.x() / pc.z() + camera.cx, camera.fy * pc.y() / pc.z() + camera.cy};
    }
    for (std::size_t t = 0; t + 2 < m.indices.size(); t += 3) {
      const std::uint32_t i0 = m.indices[t], i1 = m.indices[t + 1], i2 = m.indices[t + 2];
      if (!ok[i0] || !ok[i1] || !ok[i2]) continue;
      const Eigen::Vector2d a = px[i0], b = px[i1], c = px[i2];
      const double area = (b - a).x() * (c - a).y() - (b - a).y() * (c - a).x();
      if (area == 0.0 || !std::isfinite(area)) continue;
      const int x0 = std::max(0, static_cast<int>(std::floor(std::min({a.x(), b.x(), c.x()}) - 0.5)));
      const int x1 = std::min(camera.width - 1, static_cast<int>(std::ceil(std::max({a.x(), b.x(), c.x()}) - 0.5)));
      const int y0 = std::max(0, static_cast<int>(std::floor(std::min({a.y(), b.y(), c.y()}) - 0.5)));
      const int y1 = std::min(camera.height - 1, static_cast<int>(std::ceil(std::max({a.y(), b.y(), c.y()}) - 0.5)));
      const double s = area > 0 ? 1.0 : -1.0;
      // Edge functions at pixel centres; a centre on an edge counts (closed triangles), so
      // abutting triangles leave no cracks.
      for (int y = y0; y <= y1; ++y) {
        const double v = y + 0.5;
        for (int x = x0; x <= x1; ++x) {
          const double u = x + 0.5;
          const double e0 = s * ((b.x() - a.x()) * (v - a.y()) - (b.y() - a.y()) * (u - a.x()));
          const double e1 = s * ((c.x() - b.x()) * (v - b.y()) - (c.y() - b.y()) * (u - b.x()));
          const double e2 = s * ((a.x() - c.x()) * (v - c.y()) - (a.y() - c.y()) * (u - c.x()));
          if (e0 >= 0 && e1 >= 0 && e2 >= 0) mask.set(x, y, true);
        }
      }
    }
  }
  return mask;
}

}  // namespace treerecon
