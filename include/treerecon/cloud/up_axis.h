#pragma once
// Which axis of a tree cloud points up, and the turn into the Z-up frame the pipeline assumes
// (clean, skeleton, fit: "height" is z). Outputs are turned back into the input's frame.
//
// Detection (detect_up_axis): a tree is taller than wide and stands on a trunk, so along the up
// axis the points' spread across that axis is smallest at the low end (the trunk base). Each
// axis scores its extent over the larger other extent, divided by the spread of its lowest
// slab of points over the whole cloud's spread. Z is kept unless another axis has a clear
// trunk at its low end and scores well above Z, so Z-up clouds are not turned: wide leaf-on
// crowns, stems clipped to a cylinder, sparse airborne scans (docs/fit.md).
#include <string>

#include "treerecon/core/cylinder_model.h"
#include "treerecon/core/mesh.h"
#include "treerecon/core/point_cloud.h"
#include "treerecon/core/skeleton.h"

namespace treerecon {

enum class UpChoice : std::uint8_t { X, Y, Z, Auto };

// "x", "y", "z" or "auto" (case-insensitive); throws InputError naming `option` otherwise.
UpChoice parse_up_choice(const std::string& text, const std::string& option = "--up");

struct UpDetection {
  int axis = 2;  // 0 x, 1 y, 2 z: the axis chosen
  // Per axis: extent (2nd-98th percentile, in the cloud's units) and the spread of the low
  // end's slab over the whole cloud's spread across the axis (small: a trunk).
  double extent[3] = {0, 0, 0};
  double low_ratio[3] = {1, 1, 1};
  double score[3] = {0, 0, 0};  // extent / larger other extent / low_ratio
};

// Deterministic; clouds with fewer than 200 points are taken as Z-up.
UpDetection detect_up_axis(const PointCloud& cloud);

// A proper rotation (a permutation of the axes, exact in floating point) taking the input's
// frame to Z-up: x-up (x,y,z) -> (y,z,x); y-up (x,y,z) -> (x,-z,y) (as the glTF convention).
class UpFrame {
 public:
  UpFrame() = default;
  explicit UpFrame(int up_axis);

  int up_axis() const noexcept { return axis_; }
  bool identity() const noexcept { return axis_ == 2; }
  // "x", "y" or "z".
  char name() const noexcept { return "xyz"[axis_]; }

  Eigen::Vector3d to_z_up(const Eigen::Vector3d& p) const;
  Eigen::Vector3d from_z_up(const Eigen::Vector3d& p) const;

  // Input frame -> Z-up (origin and attributes turned too; world coordinates stay exact).
  void to_z_up(PointCloud& cloud) const;
  void to_z_up(Skeleton& skeleton) const;
  // Z-up -> input frame. A Y-up input gives meshes, skeletons and cylinder models marked
  // UpAxis::Y (so glTF writes them as stored); an X-up input keeps the Z marking (UpAxis has no
  // X), with the geometry in the input's frame.
  void from_z_up(PointCloud& cloud) const;
  void from_z_up(Mesh& mesh) const;
  void from_z_up(Skeleton& skeleton) const;
  CylinderModel from_z_up(const CylinderModel& model) const;

 private:
  int axis_ = 2;
};

}  // namespace treerecon
