#include "treerecon/cloud/up_axis.h"

#include <algorithm>
#include <cctype>
#include <cmath>

#include <tbb/parallel_for.h>

#include "treerecon/core/error.h"

namespace treerecon {

namespace {

// Detection works on at most this many points (every k-th point: deterministic).
constexpr std::size_t kDetectionSample = 50'000;
constexpr std::size_t kMinPointsForDetection = 200;
// The low-end slab: points within this share of the extent above the 2nd percentile.
constexpr double kSlabShare = 0.05;
// Fewer points than this in the slab: no trunk signal (ratio 1).
constexpr std::size_t kMinSlabPoints = 20;
// Extent between these quantiles (a few stray points do not stretch it).
constexpr double kExtentLow = 0.02, kExtentHigh = 0.98;
// Spread across an axis: the median distance from the median point (robust to strays).
constexpr double kSpreadQuantile = 0.5;
// Another axis is taken as up only with a narrow low end (slab spread at most this share of
// the whole cloud's) and a score at least kScoreMargin times Z's; of two such axes the higher
// score wins (a lying tree's branch tips make narrow ends too, but its trunk axis is the
// longer one). On the shared corpus the Z-up clouds score Z highest, except a wide street
// tree (ALS) whose Y score is 0.93 of Z's; the Y-up peach scores 2.6 times Z.
constexpr double kTrunkRatio = 0.3;
constexpr double kScoreMargin = 2.0;

double quantile(std::vector<double>& v, double q) {
  if (v.empty()) return 0.0;
  const auto k = static_cast<std::size_t>(std::clamp(q, 0.0, 1.0) * static_cast<double>(v.size() - 1));
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
  return v[k];
}

// Spread of points (given by index into `pts`) across `axis`: the kSpreadQuantile of the
// distance from the per-coordinate median in the other two coordinates.
double spread_across(const std::vector<Eigen::Vector3d>& pts, const std::vector<std::size_t>& idx, int axis) {
  if (idx.empty()) return 0.0;
  const int u = (axis + 1) % 3, w = (axis + 2) % 3;
  std::vector<double> a(idx.size()), b(idx.size());
  for (std::size_t i = 0; i < idx.size(); ++i) {
    a[i] = pts[idx[i]][u];
    b[i] = pts[idx[i]][w];
  }
  const double ma = quantile(a, 0.5), mb = quantile(b, 0.5);
  std::vector<double> d(idx.size());
  for (std::size_t i = 0; i < idx.size(); ++i) d[i] = std::hypot(pts[idx[i]][u] - ma, pts[idx[i]][w] - mb);
  return quantile(d, kSpreadQuantile);
}

}  // namespace

UpChoice parse_up_choice(const std::string& text, const std::string& option) {
  std::string t = text;
  for (char& c : t) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  if (t == "x") return UpChoice::X;
  if (t == "y") return UpChoice::Y;
  if (t == "z") return UpChoice::Z;
  if (t == "auto") return UpChoice::Auto;
  throw InputError(option, "'" + text + "' is not an up axis (x, y, z or auto)");
}

UpDetection detect_up_axis(const PointCloud& cloud) {
  UpDetection r;
  if (cloud.size() < kMinPointsForDetection) return r;
  const std::size_t step = std::max<std::size_t>(1, cloud.size() / kDetectionSample);
  std::vector<Eigen::Vector3d> pts;
  pts.reserve(cloud.size() / step + 1);
  for (std::size_t i = 0; i < cloud.size(); i += step) pts.push_back(cloud.positions()[i].cast<double>());
  std::vector<std::size_t> all(pts.size());
  for (std::size_t i = 0; i < all.size(); ++i) all[i] = i;
  // The three axes on their own (parallel: each writes its own entries).
  tbb::parallel_for(0, 3, [&](int a) {
    std::vector<double> c(pts.size());
    for (std::size_t i = 0; i < pts.size(); ++i) c[i] = pts[i][a];
    const double lo = quantile(c, kExtentLow), hi = quantile(c, kExtentHigh);
    r.extent[a] = hi - lo;
    const double top = lo + kSlabShare * (hi - lo);
    std::vector<std::size_t> slab;
    for (std::size_t i = 0; i < pts.size(); ++i) {
      if (pts[i][a] <= top) slab.push_back(i);
    }
    const double whole = spread_across(pts, all, a);
    r.low_ratio[a] = whole > 0 && slab.size() >= kMinSlabPoints ? spread_across(pts, slab, a) / whole : 1.0;
  });
  for (int a = 0; a < 3; ++a) {
    // Tall (extent over the larger other extent) and standing on a trunk (small low ratio).
    const double other = std::max(r.extent[(a + 1) % 3], r.extent[(a + 2) % 3]);
    r.score[a] = other > 0 ? r.extent[a] / other / std::max(r.low_ratio[a], 1e-3) : 0.0;
  }
  for (int a = 0; a < 2; ++a) {
    if (r.low_ratio[a] <= kTrunkRatio && r.score[a] >= kScoreMargin * r.score[2] &&
        (r.axis == 2 || r.score[a] > r.score[r.axis]))
      r.axis = a;
  }
  return r;
}

UpFrame::UpFrame(int up_axis) : axis_(up_axis) {
  if (up_axis < 0 || up_axis > 2) throw InternalError("UpFrame", "axis must be 0, 1 or 2");
}

Eigen::Vector3d UpFrame::to_z_up(const Eigen::Vector3d& p) const {
  switch (axis_) {
    case 0: return {p.y(), p.z(), p.x()};
    case 1: return {p.x(), -p.z(), p.y()};
    default: return p;
  }
}

Eigen::Vector3d UpFrame::from_z_up(const Eigen::Vector3d& p) const {
  switch (axis_) {
    case 0: return {p.z(), p.x(), p.y()};
    case 1: return {p.x(), p.z(), -p.y()};
    default: return p;
  }
}

namespace {

template <class F>
void turn_cloud(PointCloud& cloud, F turn) {
  // Permutations and sign flips are exact in float and double: world coordinates keep every digit.
  std::vector<Eigen::Vector3f> pos = std::move(cloud.positions());
  cloud.positions().clear();
  cloud.set_origin(turn(cloud.origin()));  // no points: nothing shifted
  for (auto& p : pos) p = turn(p.cast<double>()).template cast<float>();
  cloud.positions() = std::move(pos);
  for (auto& n : cloud.normals()) n = turn(n.cast<double>()).template cast<float>();
}

}  // namespace

void UpFrame::to_z_up(PointCloud& cloud) const {
  if (identity()) return;
  turn_cloud(cloud, [this](const Eigen::Vector3d& p) { return to_z_up(p); });
  cloud.set_up(UpAxis::Z);
}

void UpFrame::from_z_up(PointCloud& cloud) const {
  if (identity()) return;
  turn_cloud(cloud, [this](const Eigen::Vector3d& p) { return from_z_up(p); });
  cloud.set_up(axis_ == 1 ? UpAxis::Y : UpAxis::Z);
}

void UpFrame::to_z_up(Skeleton& skeleton) const {
  if (identity()) return;
  for (std::size_t i = 0; i < skeleton.size(); ++i) {
    auto& n = skeleton.node(static_cast<int>(i));
    n.position = to_z_up(n.position);
  }
  skeleton.set_up(UpAxis::Z);
}

void UpFrame::from_z_up(Skeleton& skeleton) const {
  if (identity()) return;
  for (std::size_t i = 0; i < skeleton.size(); ++i) {
    auto& n = skeleton.node(static_cast<int>(i));
    n.position = from_z_up(n.position);
  }
  skeleton.set_up(axis_ == 1 ? UpAxis::Y : UpAxis::Z);
}

void UpFrame::from_z_up(Mesh& mesh) const {
  if (identity()) return;
  mesh.origin = from_z_up(mesh.origin);
  for (auto& p : mesh.positions) p = from_z_up(p.cast<double>()).cast<float>();
  for (auto& n : mesh.normals) n = from_z_up(n.cast<double>()).cast<float>();
  mesh.up = axis_ == 1 ? UpAxis::Y : UpAxis::Z;
}

CylinderModel UpFrame::from_z_up(const CylinderModel& model) const {
  if (identity()) return model;
  std::vector<QsmCylinder> cyl = model.cylinders();
  for (auto& c : cyl) {
    c.start = from_z_up(c.start);
    c.axis = from_z_up(c.axis);
  }
  return CylinderModel(std::move(cyl), axis_ == 1 ? UpAxis::Y : UpAxis::Z);
}

}  // namespace treerecon
