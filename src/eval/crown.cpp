#include "treerecon/eval/crown.h"

#include <libqhull_r/qhull_ra.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>
#include <string>

namespace treerecon {

namespace {

constexpr std::size_t kMinCrownPoints = 10;  // fewer points make no hull worth a figure
constexpr std::size_t kMinOffStemPoints =
    5;                                     // a band needs this many points away from the stem ...
constexpr double kMinOffStemShare = 0.1;   // ... and this share of its points
constexpr double kFallbackAxisBand = 1.0;  // m: lowest points that place a missing stem axis
constexpr double kStemSearch = 1.0;        // m around the axis for the stem radius
constexpr double kConcaveSpacingFactor =
    3.0;  // concave length >= this x projected point spacing ...
constexpr double kConcaveMinLength =
    0.4;  // ... and >= this (m; the oak's database areas within 3 %)
constexpr double kConcaveCellsPerLength = 5.0;  // raster cells across the concave length
constexpr int kMaxRasterCells = 4000;           // per side: caps the raster's memory

struct Frame {
  int up = 2, a = 0, b = 1;  // up axis and the two ground-plane axes
  explicit Frame(UpAxis u) {
    if (u == UpAxis::Y) {
      up = 1;
      a = 0;
      b = 2;
    }
  }
};

double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

// Horizontal axis position at height h (relative frame), walking the polyline bottom up.
Eigen::Vector2d axis_at(const std::vector<Eigen::Vector3d>& axis, const Frame& f, double h) {
  if (h <= axis.front()[f.up]) return {axis.front()[f.a], axis.front()[f.b]};
  for (std::size_t i = 0; i + 1 < axis.size(); ++i) {
    const Eigen::Vector3d& p = axis[i];
    const Eigen::Vector3d& q = axis[i + 1];
    const double lo = std::min(p[f.up], q[f.up]), hi = std::max(p[f.up], q[f.up]);
    if (h < lo || h > hi) continue;
    const double t = hi > lo ? (h - p[f.up]) / (q[f.up] - p[f.up]) : 0.0;
    const Eigen::Vector3d x = p + t * (q - p);
    return {x[f.a], x[f.b]};
  }
  return {axis.back()[f.a], axis.back()[f.b]};
}

// Concave footprint: points rasterised (cell = length / kConcaveCellsPerLength), closed with a
// disc of diameter `length` (dilation then erosion, by a 3-4 chamfer distance transform,
// Borgefors 1986, within 8 % of Euclidean), holes filled (the cells the border cannot reach).
// Written here, not with OpenCV, so the light `treerecon` stays free of OpenCV (docs/cli.md:
// its start-up and peak memory, issue #7).
std::vector<int> chamfer(const std::vector<std::uint8_t>& set, int w, int h) {
  constexpr int kFar = 1 << 29;
  std::vector<int> d(set.size());
  for (std::size_t i = 0; i < set.size(); ++i) d[i] = set[i] ? 0 : kFar;
  auto at = [&](int x, int y) -> int& { return d[static_cast<std::size_t>(y) * static_cast<std::size_t>(w) + static_cast<std::size_t>(x)]; };
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      int& v = at(x, y);
      if (x > 0) v = std::min(v, at(x - 1, y) + 3);
      if (y > 0) {
        v = std::min(v, at(x, y - 1) + 3);
        if (x > 0) v = std::min(v, at(x - 1, y - 1) + 4);
        if (x + 1 < w) v = std::min(v, at(x + 1, y - 1) + 4);
      }
    }
  }
  for (int y = h - 1; y >= 0; --y) {
    for (int x = w - 1; x >= 0; --x) {
      int& v = at(x, y);
      if (x + 1 < w) v = std::min(v, at(x + 1, y) + 3);
      if (y + 1 < h) {
        v = std::min(v, at(x, y + 1) + 3);
        if (x + 1 < w) v = std::min(v, at(x + 1, y + 1) + 4);
        if (x > 0) v = std::min(v, at(x - 1, y + 1) + 4);
      }
    }
  }
  return d;
}

double concave_area(const std::vector<Eigen::Vector2d>& pts, double length) {
  Eigen::Vector2d lo = pts.front(), hi = pts.front();
  for (const auto& p : pts) {
    lo = lo.cwiseMin(p);
    hi = hi.cwiseMax(p);
  }
  const double extent = std::max(hi.x() - lo.x(), hi.y() - lo.y());
  const double cell = std::max(length / kConcaveCellsPerLength, extent / (kMaxRasterCells - 1));
  const int r = std::max(1, static_cast<int>(std::lround(0.5 * length / cell)));
  const int pad = r + 2;  // the closing must not touch the border
  const int w = static_cast<int>(std::ceil((hi.x() - lo.x()) / cell)) + 1 + 2 * pad;
  const int h = static_cast<int>(std::ceil((hi.y() - lo.y()) / cell)) + 1 + 2 * pad;
  const std::size_t n = static_cast<std::size_t>(w) * static_cast<std::size_t>(h);
  std::vector<std::uint8_t> img(n, 0);
  for (const auto& p : pts) {
    const int x = static_cast<int>(std::lround((p.x() - lo.x()) / cell)) + pad;
    const int y = static_cast<int>(std::lround((p.y() - lo.y()) / cell)) + pad;
    img[static_cast<std::size_t>(y) * static_cast<std::size_t>(w) + static_cast<std::size_t>(x)] = 1;
  }
  // Closing: dilate (within r of a point), then erode (within r of the outside).
  const int limit = 3 * r;  // chamfer units
  std::vector<int> d = chamfer(img, w, h);
  for (std::size_t i = 0; i < n; ++i) img[i] = d[i] <= limit ? 0 : 1;  // the outside of the dilation
  d = chamfer(img, w, h);
  for (std::size_t i = 0; i < n; ++i) img[i] = d[i] <= limit ? 0 : 1;  // 1 = closed footprint
  // Fill holes: flood the background from the border; what it cannot reach is inside.
  std::vector<std::uint8_t> outside(n, 0);
  std::vector<std::size_t> stack;
  auto push = [&](int x, int y) {
    const std::size_t i = static_cast<std::size_t>(y) * static_cast<std::size_t>(w) + static_cast<std::size_t>(x);
    if (!img[i] && !outside[i]) {
      outside[i] = 1;
      stack.push_back(i);
    }
  };
  for (int x = 0; x < w; ++x) {
    push(x, 0);
    push(x, h - 1);
  }
  for (int y = 0; y < h; ++y) {
    push(0, y);
    push(w - 1, y);
  }
  while (!stack.empty()) {
    const std::size_t i = stack.back();
    stack.pop_back();
    const int x = static_cast<int>(i % static_cast<std::size_t>(w)), y = static_cast<int>(i / static_cast<std::size_t>(w));
    if (x > 0) push(x - 1, y);
    if (x + 1 < w) push(x + 1, y);
    if (y > 0) push(x, y - 1);
    if (y + 1 < h) push(x, y + 1);
  }
  std::size_t inside = 0;
  for (std::size_t i = 0; i < n; ++i) inside += !outside[i];
  return static_cast<double>(inside) * cell * cell;
}

// Andrew's monotone chain (Andrew 1979), counter-clockwise, in double precision.
std::vector<Eigen::Vector2d> convex_hull_2d(std::vector<Eigen::Vector2d> p) {
  std::sort(p.begin(), p.end(), [](const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
    return a.x() != b.x() ? a.x() < b.x() : a.y() < b.y();
  });
  p.erase(std::unique(p.begin(), p.end()), p.end());
  if (p.size() < 3) return p;
  auto cross = [](const Eigen::Vector2d& o, const Eigen::Vector2d& a, const Eigen::Vector2d& b) {
    return (a.x() - o.x()) * (b.y() - o.y()) - (a.y() - o.y()) * (b.x() - o.x());
  };
  std::vector<Eigen::Vector2d> hull(2 * p.size());
  std::size_t k = 0;
  for (std::size_t i = 0; i < p.size(); ++i) {
    while (k >= 2 && cross(hull[k - 2], hull[k - 1], p[i]) <= 0) --k;
    hull[k++] = p[i];
  }
  for (std::size_t i = p.size() - 1, t = k + 1; i-- > 0;) {
    while (k >= t && cross(hull[k - 2], hull[k - 1], p[i]) <= 0) --k;
    hull[k++] = p[i];
  }
  hull.resize(k - 1);
  return hull;
}

}  // namespace

StemAxis stem_axis(const CylinderModel& model) {
  StemAxis s;
  std::vector<const QsmCylinder*> stem;
  for (const QsmCylinder& c : model.cylinders()) {
    if (c.branch == 0) stem.push_back(&c);
  }
  if (stem.empty()) return s;
  std::sort(stem.begin(), stem.end(), [](const QsmCylinder* x, const QsmCylinder* y) {
    return x->position_in_branch < y->position_in_branch;
  });
  for (const QsmCylinder* c : stem) s.points.push_back(c->start);
  s.points.push_back(stem.back()->end());
  return s;
}

Spread convex_spread(const std::vector<Eigen::Vector2d>& points) {
  Spread s;
  if (points.size() < 3) return s;
  // Centred first, so large georeferenced coordinates keep their digits in the products.
  Eigen::Vector2d c = Eigen::Vector2d::Zero();
  for (const auto& p : points) c += p;
  c /= static_cast<double>(points.size());
  std::vector<Eigen::Vector2d> pts;
  pts.reserve(points.size());
  for (const auto& p : points) pts.push_back(p - c);
  const std::vector<Eigen::Vector2d> hull = convex_hull_2d(std::move(pts));
  if (hull.size() < 3) return s;
  double twice = 0.0;  // shoelace
  for (std::size_t i = 0; i < hull.size(); ++i) {
    const Eigen::Vector2d& a = hull[i];
    const Eigen::Vector2d& b = hull[(i + 1) % hull.size()];
    twice += a.x() * b.y() - a.y() * b.x();
  }
  s.area = 0.5 * std::abs(twice);
  // Longest spread: the hull's diameter (hulls have few vertices: all pairs).
  std::size_t bi = 0, bj = 0;
  double best = -1.0;
  for (std::size_t i = 0; i < hull.size(); ++i) {
    for (std::size_t j = i + 1; j < hull.size(); ++j) {
      const double l = (hull[i] - hull[j]).squaredNorm();
      if (l > best) {
        best = l;
        bi = i;
        bj = j;
      }
    }
  }
  s.longest = std::sqrt(best);
  if (s.longest <= 0) return s;
  const Eigen::Vector2d d = hull[bi] - hull[bj];
  const Eigen::Vector2d n(-d.y() / s.longest, d.x() / s.longest);
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (const Eigen::Vector2d& p : hull) {
    const double t = n.dot(p);
    lo = std::min(lo, t);
    hi = std::max(hi, t);
  }
  s.perpendicular = hi - lo;
  return s;
}

double convex_hull_volume(const std::vector<Eigen::Vector3d>& points) {
  if (points.size() < 4) return 0.0;
  Eigen::Vector3d c = Eigen::Vector3d::Zero();
  for (const auto& p : points) c += p;
  c /= static_cast<double>(points.size());
  std::vector<coordT> coords;
  coords.reserve(3 * points.size());
  for (const auto& p : points) {
    for (int k = 0; k < 3; ++k) coords.push_back(p[k] - c[k]);
  }
  // Qhull reports flat or too small inputs on its error stream: keep them off the terminal.
  std::unique_ptr<std::FILE, int (*)(std::FILE*)> sink(std::tmpfile(), &std::fclose);
  qhT qh_qh;
  qhT* qh = &qh_qh;
  qh_zero(qh, sink.get());
  char cmd[] = "qhull Qt";
  double volume = 0.0;
  const int code = qh_new_qhull(qh, 3, static_cast<int>(points.size()), coords.data(), False, cmd,
                                nullptr, sink.get());
  if (code == 0) {
    qh_getarea(qh, qh->facet_list);
    volume = qh->totvol;
  }
  qh_freeqhull(qh, !qh_ALL);
  int curlong = 0, totlong = 0;
  qh_memfreeshort(qh, &curlong, &totlong);
  return std::isfinite(volume) && volume > 0 ? volume : 0.0;
}

std::optional<CrownMetrics> crown_metrics(const PointCloud& cloud, const StemAxis& stem,
                                          const CrownOptions& o) {
  if (cloud.size() < kMinCrownPoints) return std::nullopt;
  const Frame f(cloud.up());
  const auto& pos = cloud.positions();
  auto height = [&](std::size_t i) { return static_cast<double>(pos[i][f.up]); };
  auto ground = [&](std::size_t i) { return Eigen::Vector2d(pos[i][f.a], pos[i][f.b]); };
  double h_min = std::numeric_limits<double>::infinity(), h_max = -h_min;
  for (std::size_t i = 0; i < pos.size(); ++i) {
    h_min = std::min(h_min, height(i));
    h_max = std::max(h_max, height(i));
  }

  // The stem axis in the cloud's relative frame; without one, a vertical through the lowest points.
  std::vector<Eigen::Vector3d> axis;
  for (const auto& p : stem.points) axis.push_back(p - cloud.origin());
  if (axis.empty()) {
    std::vector<double> xs, ys;
    for (std::size_t i = 0; i < pos.size(); ++i) {
      if (height(i) > h_min + kFallbackAxisBand) continue;
      xs.push_back(pos[i][f.a]);
      ys.push_back(pos[i][f.b]);
    }
    Eigen::Vector3d bottom = Eigen::Vector3d::Zero();
    bottom[f.a] = median(xs);
    bottom[f.b] = median(ys);
    bottom[f.up] = h_min;
    Eigen::Vector3d top = bottom;
    top[f.up] = h_max;
    axis = {bottom, top};
  }
  double radius = stem.radius;
  if (!(radius > 0) || !std::isfinite(radius)) {
    // Median distance of the points 1-2 m up (above the flare and ground clutter) near the
    // axis from their median centre: the stem radius as the points show it.
    std::vector<std::size_t> near;
    std::vector<double> xs, ys;
    for (std::size_t i = 0; i < pos.size(); ++i) {
      const double h = height(i) - h_min;
      if (h < kFallbackAxisBand || h > 2 * kFallbackAxisBand) continue;
      if ((ground(i) - axis_at(axis, f, height(i))).norm() > kStemSearch) continue;
      near.push_back(i);
      xs.push_back(ground(i).x());
      ys.push_back(ground(i).y());
    }
    const Eigen::Vector2d c(median(xs), median(ys));
    std::vector<double> d;
    for (std::size_t i : near) d.push_back((ground(i) - c).norm());
    radius = d.size() >= kMinOffStemPoints ? median(d) : 0.0;  // no stem seen: the clearance alone
  }
  const double reach = std::max(o.spread_factor * radius, radius + o.min_clearance);

  // The tree's base: the stem's foot, lowered to the lowest point beside it.
  double base = axis.front()[f.up];
  const Eigen::Vector2d foot(axis.front()[f.a], axis.front()[f.b]);
  for (std::size_t i = 0; i < pos.size(); ++i) {
    if ((ground(i) - foot).norm() <= reach) base = std::min(base, height(i));
  }

  // Per band: points, points away from the stem, and the lowest of those.
  const double band = o.band > 0 ? o.band : 0.5;
  const std::size_t bands =
      static_cast<std::size_t>(std::max(0.0, std::floor((h_max - base) / band))) + 1;
  // The stem's centre per band: the median of the band's points within reach of the axis (or
  // of the band below's centre, which follows a leaning stem the model or a vertical missed).
  std::vector<std::vector<std::size_t>> in_band(bands);
  for (std::size_t i = 0; i < pos.size(); ++i) {
    const double h = height(i) - base;
    if (h >= 0) in_band[std::min(bands - 1, static_cast<std::size_t>(h / band))].push_back(i);
  }
  std::vector<Eigen::Vector2d> centre(bands);
  for (std::size_t k = 0; k < bands; ++k) {
    const Eigen::Vector2d guess = axis_at(axis, f, base + (static_cast<double>(k) + 0.5) * band);
    centre[k] = guess;
    const Eigen::Vector2d below = k > 0 ? centre[k - 1] : guess;
    // A model's axis is tried first; a vertical stand-in only after the band below.
    const bool modelled = !stem.points.empty();
    for (const Eigen::Vector2d& from : {modelled ? guess : below, modelled ? below : guess}) {
      std::vector<double> xs, ys;
      for (std::size_t i : in_band[k]) {
        if ((ground(i) - from).norm() > reach) continue;
        xs.push_back(ground(i).x());
        ys.push_back(ground(i).y());
      }
      if (xs.size() >= kMinOffStemPoints) {
        centre[k] = {median(xs), median(ys)};
        break;
      }
    }
  }
  std::vector<std::size_t> total(bands, 0), off(bands, 0);
  std::vector<double> lowest_off(bands, std::numeric_limits<double>::infinity());
  for (std::size_t i = 0; i < pos.size(); ++i) {
    const double h = height(i) - base;
    if (h < 0) continue;
    const auto k = std::min(bands - 1, static_cast<std::size_t>(h / band));
    ++total[k];
    if ((ground(i) - centre[k]).norm() > reach) {
      ++off[k];
      lowest_off[k] = std::min(lowest_off[k], h);
    }
  }
  auto is_crown = [&](std::size_t k) {
    return off[k] >= kMinOffStemPoints &&
           static_cast<double>(off[k]) >= kMinOffStemShare * static_cast<double>(total[k]);
  };
  std::optional<std::size_t> first;
  const auto window = static_cast<std::size_t>(std::max(1, o.sustain_window));
  const auto needed = static_cast<std::size_t>(std::clamp(o.sustain_bands, 1, o.sustain_window));
  for (std::size_t k = 0; k < bands && !first; ++k) {
    if (!is_crown(k)) continue;
    // Bands above the top of the tree do not exist: a crown in the last bands still counts.
    const std::size_t end = std::min(bands, k + window);
    std::size_t n = 0;
    for (std::size_t j = k; j < end; ++j) n += is_crown(j) ? 1 : 0;
    if (n >= std::min(needed, end - k)) first = k;
  }
  if (!first) return std::nullopt;

  CrownMetrics m;
  m.base = base;
  m.base_height = lowest_off[*first];
  std::vector<Eigen::Vector2d> flat;
  std::vector<Eigen::Vector3d> solid;
  for (std::size_t i = 0; i < pos.size(); ++i) {
    if (height(i) - base < m.base_height) continue;
    flat.push_back(ground(i));
    solid.push_back(pos[i].cast<double>());
  }
  m.points = flat.size();
  if (m.points < kMinCrownPoints) return std::nullopt;
  const Spread s = convex_spread(flat);
  m.projection_area_convex = s.area;
  m.diameter_max = s.longest;
  m.diameter_perpendicular = s.perpendicular;
  m.diameter_mean = 0.5 * (s.longest + s.perpendicular);
  const double spacing = std::sqrt(s.area / static_cast<double>(m.points));
  m.concave_length = o.concave_length > 0
                         ? o.concave_length
                         : std::max(kConcaveSpacingFactor * spacing, kConcaveMinLength);
  // The raster adds up to half a cell at the rim; the concave hull never exceeds the convex one.
  m.projection_area_concave = std::min(s.area, concave_area(flat, m.concave_length));
  m.volume = convex_hull_volume(solid);
  return m;
}

void set_crown(TreeSummary& summary, const std::optional<CrownMetrics>& crown) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  summary.crown_base_height = crown ? crown->base_height : nan;
  summary.crown_projection_area_convex = crown ? crown->projection_area_convex : nan;
  summary.crown_projection_area_concave = crown ? crown->projection_area_concave : nan;
  summary.crown_diameter_mean = crown ? crown->diameter_mean : nan;
  summary.crown_volume = crown ? crown->volume : nan;
}

}  // namespace treerecon
