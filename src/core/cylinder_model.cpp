#include "treerecon/core/cylinder_model.h"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "treerecon/core/error.h"

namespace treerecon {

double QsmCylinder::volume() const { return std::numbers::pi * radius * radius * length; }

CylinderModel CylinderModel::from_skeleton(const Skeleton& skeleton) {
  std::vector<QsmCylinder> out;
  if (skeleton.empty()) return CylinderModel({}, skeleton.up());
  const std::vector<Branch> axes = skeleton.axes();
  // The cylinder ending at each node, to link a branch's first cylinder to its parent.
  std::vector<int> cylinder_ending_at(skeleton.size(), -1);
  std::vector<int> branch_of_axis(axes.size(), -1);
  int branches = 0;
  for (std::size_t a = 0; a < axes.size(); ++a) {
    const Branch& axis = axes[a];
    int previous = -1;
    int position = 0;
    for (std::size_t k = 1; k < axis.nodes.size(); ++k) {
      const SkeletonNode& p = skeleton.node(axis.nodes[k - 1]);
      const SkeletonNode& q = skeleton.node(axis.nodes[k]);
      const Eigen::Vector3d d = q.position - p.position;
      const double length = d.norm();
      if (!(length > 0.0)) {
        cylinder_ending_at[static_cast<std::size_t>(axis.nodes[k])] =
            cylinder_ending_at[static_cast<std::size_t>(axis.nodes[k - 1])];
        continue;
      }
      if (branch_of_axis[a] < 0) branch_of_axis[a] = branches++;
      QsmCylinder c;
      c.start = p.position;
      c.axis = d / length;
      c.length = length;
      c.radius = 0.5 * (p.radius + q.radius);
      c.unmodified_radius = c.radius;
      c.branch = branch_of_axis[a];
      c.branch_order = axis.order;
      c.position_in_branch = position++;
      c.parent = previous >= 0 ? previous : cylinder_ending_at[static_cast<std::size_t>(axis.nodes[k - 1])];
      const int id = static_cast<int>(out.size());
      if (previous >= 0) out[static_cast<std::size_t>(previous)].extension = id;
      out.push_back(c);
      cylinder_ending_at[static_cast<std::size_t>(axis.nodes[k])] = id;
      previous = id;
    }
  }
  return CylinderModel(std::move(out), skeleton.up());
}

TreeSummary CylinderModel::summary() const {
  TreeSummary s;
  if (cylinders_.empty()) return s;
  const int up = up_ == UpAxis::Z ? 2 : 1;
  double low = INFINITY, high = -INFINITY;
  std::vector<int> branch_order;
  for (const QsmCylinder& c : cylinders_) {
    const double v = c.volume();
    s.total_volume += v;
    s.total_area += 2.0 * std::numbers::pi * c.radius * c.length;
    if (c.branch_order == 0) {
      s.trunk_volume += v;
      s.trunk_length += c.length;
    } else {
      s.branch_volume += v;
      s.branch_length += c.length;
    }
    const auto order = static_cast<std::size_t>(std::max(0, c.branch_order));
    if (s.volume_by_order.size() <= order) s.volume_by_order.resize(order + 1, 0.0);
    s.volume_by_order[order] += v;
    s.max_branch_order = std::max(s.max_branch_order, c.branch_order);
    low = std::min({low, c.start[up], c.end()[up]});
    high = std::max({high, c.start[up], c.end()[up]});
    const auto b = static_cast<std::size_t>(std::max(0, c.branch));
    if (branch_order.size() <= b) branch_order.resize(b + 1, -1);
    branch_order[b] = c.branch_order;
  }
  s.height = high - low;
  s.branch_count = static_cast<int>(std::count_if(branch_order.begin(), branch_order.end(), [](int o) { return o >= 1; }));
  // DBH: the stem cylinder that spans 1.3 m along the stem from its base (TreeQSM's DBHqsm).
  std::vector<const QsmCylinder*> stem;
  for (const QsmCylinder& c : cylinders_)
    if (c.branch_order == 0) stem.push_back(&c);
  std::stable_sort(stem.begin(), stem.end(), [](const QsmCylinder* a, const QsmCylinder* b) {
    return a->position_in_branch < b->position_in_branch;
  });
  double along = 0.0;
  for (const QsmCylinder* c : stem) {
    if (along + c->length >= 1.3) {
      s.dbh = 2.0 * c->radius;
      break;
    }
    along += c->length;
  }
  return s;
}

void CylinderModel::validate(const std::string& source) const {
  const int n = static_cast<int>(cylinders_.size());
  for (int i = 0; i < n; ++i) {
    const QsmCylinder& c = cylinders_[static_cast<std::size_t>(i)];
    const std::string at = "cylinder " + std::to_string(i + 1);
    if (!c.start.allFinite() || !c.axis.allFinite() || !std::isfinite(c.radius) || !std::isfinite(c.length))
      throw InputError(source, at + ": non-finite value");
    if (c.radius < 0.0 || c.length < 0.0) throw InputError(source, at + ": negative radius or length");
    if (std::abs(c.axis.norm() - 1.0) > 1e-3) throw InputError(source, at + ": axis is not a unit vector");
    if (c.parent < -1 || c.parent >= n) throw InputError(source, at + ": parent out of range");
    if (c.parent >= i) throw InputError(source, at + ": parent must come before its child");
    if (c.extension < -1 || c.extension >= n || (c.extension >= 0 && c.extension <= i))
      throw InputError(source, at + ": extension out of range");
    if (c.branch < 0 || c.branch >= n) throw InputError(source, at + ": branch out of range");
    if (c.branch_order < 0) throw InputError(source, at + ": negative branch order");
  }
}

}  // namespace treerecon
