#pragma once
// CPU preview of a finished tree (front and three-quarter views side by side, PNG) for users
// without a 3D viewer, and front orthographic silhouettes for the report's IoU metric.
// Frame: Y up; the front view looks along -Z (x to the right, y up).
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "treerecon/core/mesh.h"
#include "treerecon/core/skeleton.h"
#include "treerecon/core/types.h"

namespace treerecon {

// The part of the XY plane a front silhouette covers. Pixel (col, row) has its centre at
// x = x_min + (col + 0.5) * (x_max - x_min) / width, y = y_max - (row + 0.5) * (y_max - y_min) / height
// (row 0 at the top, like an image mask).
struct ViewBox {
  double x_min = -1, x_max = 1, y_min = 0, y_max = 2;
};

// Front orthographic silhouette of a mesh: width*height bytes, 255 covered, 0 empty. Triangles
// of alpha-masked materials with a texture are alpha-tested through their UVs.
std::vector<std::uint8_t> rasterize_front_silhouette(const Mesh& mesh, const ViewBox& box, int width, int height);

// Adds the front silhouette of the skeleton's branches (each internode a capsule of its
// radius, as the tube mesher would draw it) to `mask` (same size).
void rasterize_skeleton_front_silhouette(const Skeleton& skeleton, const ViewBox& box, int width, int height,
                                         std::vector<std::uint8_t>& mask);

// Front silhouette of a volume: a pixel is covered when some point on its line of sight
// (z within bounds) has distance < 0. Sphere tracing (the SDF is Lipschitz <= 1).
std::vector<std::uint8_t> volume_front_silhouette(const std::function<double(const Eigen::Vector3d&)>& distance,
                                                  const Aabb3d& bounds, const ViewBox& box, int width, int height);

// Intersection over union of two masks of equal size (nonzero = covered); 1 when both empty.
double silhouette_iou(const std::vector<std::uint8_t>& a, const std::vector<std::uint8_t>& b);

struct PreviewOptions {
  int view_size = 512;                 // each view is view_size x view_size pixels
  Rgb8 background{236, 240, 244};
  Rgb8 ground{200, 196, 184};
  double three_quarter_yaw_deg = 45;   // second view: turned about Y
  double three_quarter_pitch_deg = 15; // and looking slightly down
};

// RGB image (2 * view_size wide, view_size high): front view left, three-quarter view right.
// Z-buffer rasteriser, Lambert shading with one sun and ambient, vertex colours times material
// colours, alpha-tested textures. Deterministic.
std::vector<std::uint8_t> render_preview_rgb(const Mesh& mesh, const PreviewOptions& options = {});
// The same as PNG bytes.
std::vector<std::uint8_t> render_preview_png(const Mesh& mesh, const PreviewOptions& options = {});
// Writes the PNG atomically; throws IoError.
void write_preview(const std::string& path, const Mesh& mesh, const PreviewOptions& options = {});

}  // namespace treerecon
