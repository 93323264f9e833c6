#pragma once
// A pinhole camera (OpenCV's convention: x right, y down, z forward; pixel centres at
// integer + 0.5) for the synthetic photos and masks, and the coverage rasterizer that draws a
// mesh's silhouette with it. The silhouette IoU of `treerecon eval` renders the reconstruction
// with the camera stored beside the ground-truth mask, so both masks come from this code.
#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "treerecon/core/mesh.h"
#include "treerecon/image/image.h"

namespace treerecon {

struct PinholeCamera {
  int width = 512, height = 512;
  double fx = 500, fy = 500, cx = 256, cy = 256;  // pixels
  Eigen::Vector3d position = Eigen::Vector3d::Zero();  // world (metres)
  // World -> camera rotation: rows are the camera's right, down and forward axes in world.
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();

  // A camera at `position` looking at `target` with `up` pointing up in the image, vertical
  // field of view `fov_y_deg`, square pixels, principal point at the image centre.
  static PinholeCamera look_at(const Eigen::Vector3d& position, const Eigen::Vector3d& target,
                               const Eigen::Vector3d& up, double fov_y_deg, int width, int height);

  Eigen::Vector3d forward() const { return rotation.row(2).transpose(); }
  // World point -> camera frame (z = depth along forward).
  Eigen::Vector3d to_camera(const Eigen::Vector3d& p) const { return rotation * (p - position); }
  // Unit world direction of the ray through pixel coordinates (u, v) (continuous).
  Eigen::Vector3d ray_direction(double u, double v) const;

  nlohmann::json to_json() const;
  // Throws InputError(source, "<key>: what is wrong").
  static PinholeCamera from_json(const nlohmann::json& j, const std::string& source);
};

// Pixels whose centre a triangle of `meshes` covers (perspective projection, triangles with a
// vertex behind the near plane at 1 mm are clipped away). Z-up meshes and Y-up meshes are both
// drawn in the camera's world frame as given: convert before calling.
Mask rasterize_silhouette(const std::vector<Mesh>& meshes, const PinholeCamera& camera);

}  // namespace treerecon
