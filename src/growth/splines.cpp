#include "treerecon/growth/splines.h"

#include <nlohmann/json.hpp>

#include "treerecon/core/file.h"

namespace treerecon {

std::vector<Spline> skeleton_splines(const Skeleton& skeleton) {
  std::vector<Spline> out;
  const std::vector<Branch> axes = skeleton.axes();
  out.reserve(axes.size());
  for (const Branch& a : axes) {
    Spline s;
    s.order = a.order;
    s.parent = a.parent_branch;
    if (s.parent >= 0) {
      const auto& pn = axes[static_cast<std::size_t>(s.parent)].nodes;
      for (std::size_t k = 0; k < pn.size(); ++k) {
        if (pn[k] == a.nodes.front()) s.parent_point = static_cast<int>(k);
      }
    }
    for (int id : a.nodes) {
      const auto& n = skeleton.node(id);
      s.points.emplace_back(n.position.x(), n.position.y(), n.position.z(), n.radius);
    }
    out.push_back(std::move(s));
  }
  return out;
}

nlohmann::json splines_to_json(const std::vector<Spline>& splines) {
  nlohmann::json arr = nlohmann::json::array();
  for (const Spline& s : splines) {
    nlohmann::json pts = nlohmann::json::array();
    for (const auto& p : s.points) pts.push_back({p[0], p[1], p[2], p[3]});
    arr.push_back({{"order", s.order}, {"parent", s.parent}, {"parent_point", s.parent_point}, {"points", std::move(pts)}});
  }
  return {{"format", "treerecon-splines"}, {"version", 1}, {"up", "Y"}, {"units", "m"}, {"splines", std::move(arr)}};
}

void write_splines(const std::string& path, const Skeleton& skeleton) {
  const std::string text = splines_to_json(skeleton_splines(skeleton)).dump(1);
  write_file_atomically(path, [&](std::ostream& out) { out << text << '\n'; });
}

}  // namespace treerecon
