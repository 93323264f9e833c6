#pragma once
// A quantitative structure model (QSM): the tree as a list of cylinders, in TreeQSM's layout
// (Raumonen et al. 2013; Åkerblom et al. 2015), so forestry scripts that read TreeQSM's text
// export read ours. Positions are world coordinates in the input's frame and units (metres).
#include <limits>
#include <string>
#include <vector>

#include "treerecon/core/skeleton.h"

namespace treerecon {

struct QsmCylinder {
  double radius = 0.0;
  double length = 0.0;
  Eigen::Vector3d start = Eigen::Vector3d::Zero();
  Eigen::Vector3d axis = Eigen::Vector3d::UnitZ();  // unit
  int parent = -1;              // cylinder index, -1 for none (written 1-based, 0 = none)
  int extension = -1;           // the next cylinder in the same branch, -1 for none
  int branch = 0;               // branch index (written 1-based; branch 1 is the stem)
  int branch_order = 0;         // 0 for the stem
  int position_in_branch = 0;   // 0 for a branch's first cylinder (written 1-based)
  double mad = std::numeric_limits<double>::quiet_NaN();               // mean |r_i - r| (m)
  double surface_coverage = std::numeric_limits<double>::quiet_NaN();  // share 0..1
  bool added = false;           // not fitted to points (filled from neighbours)
  double unmodified_radius = std::numeric_limits<double>::quiet_NaN();  // before correction

  Eigen::Vector3d end() const { return start + axis * length; }
  double volume() const;  // pi r^2 L
};

// TreeQSM's tree data, in SI units (TreeQSM reports volumes in litres; we write m^3 and say so).
struct TreeSummary {
  double total_volume = 0.0;   // m^3
  double trunk_volume = 0.0;   // m^3, branch order 0
  double branch_volume = 0.0;  // m^3, order >= 1
  double height = 0.0;         // m, highest cylinder end minus lowest start along the up axis
  double trunk_length = 0.0;   // m
  double branch_length = 0.0;  // m, total length of order >= 1 branches
  int branch_count = 0;        // order >= 1 branches
  int max_branch_order = 0;
  double total_area = 0.0;     // m^2, lateral surface
  // Diameter at 1.3 m above the stem base along the stem (the stem cylinder there);
  // NaN when the stem is shorter than 1.3 m.
  double dbh = std::numeric_limits<double>::quiet_NaN();
  std::vector<double> volume_by_order;  // m^3, index = branch order
  // Crown figures, measured on the tree's points (eval/crown.h, docs/fit.md); NaN when not
  // measured or no crown was found. summary() leaves them NaN.
  double crown_base_height = std::numeric_limits<double>::quiet_NaN();        // m above the base
  double crown_projection_area_convex = std::numeric_limits<double>::quiet_NaN();   // m^2
  double crown_projection_area_concave = std::numeric_limits<double>::quiet_NaN();  // m^2
  double crown_diameter_mean = std::numeric_limits<double>::quiet_NaN();      // m
  double crown_volume = std::numeric_limits<double>::quiet_NaN();             // m^3, convex hull
};

class CylinderModel {
 public:
  CylinderModel() = default;
  explicit CylinderModel(std::vector<QsmCylinder> cylinders, UpAxis up = UpAxis::Z)
      : cylinders_(std::move(cylinders)), up_(up) {}

  // One cylinder per skeleton edge, radius = mean of the edge's two node radii; branches are
  // the skeleton's Gravelius axes (so branch 1 is the stem). Zero-length edges are skipped.
  static CylinderModel from_skeleton(const Skeleton& skeleton);

  const std::vector<QsmCylinder>& cylinders() const noexcept { return cylinders_; }
  std::vector<QsmCylinder>& cylinders() noexcept { return cylinders_; }
  std::size_t size() const noexcept { return cylinders_.size(); }
  bool empty() const noexcept { return cylinders_.empty(); }
  UpAxis up() const noexcept { return up_; }

  TreeSummary summary() const;

  // Checks finite values, radius >= 0, unit axes, parent/extension/branch indices in range
  // and parents before children. Throws InputError naming `source` and the cylinder at fault.
  void validate(const std::string& source) const;

 private:
  std::vector<QsmCylinder> cylinders_;
  UpAxis up_ = UpAxis::Z;
};

}  // namespace treerecon
