#include "treerecon/cloud/segment.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>
#include <queue>
#include <unordered_map>

#include "treerecon/cloud/kd_tree.h"
#include "treerecon/core/error.h"
#include "treerecon/core/random.h"
#include "treerecon/core/union_find.h"

namespace treerecon {

namespace {

constexpr float kNan = std::numeric_limits<float>::quiet_NaN();

// Ground grid: cells hold ~kGroundPointsPerCell points on average, within these bounds.
constexpr double kGroundPointsPerCell = 8.0;
constexpr double kMinGroundCell = 0.5, kMaxGroundCell = 2.0;
// A plot has ground when this many cells, and this share of the occupied ones, pass the filter.
constexpr std::size_t kMinGroundCells = 8;
constexpr double kMinGroundShare = 0.1;
// Canopy model cells hold ~kCanopyPointsPerCell points (airborne densities: 1-50 /m^2).
constexpr double kCanopyPointsPerCell = 4.0;
constexpr double kMinCanopyCell = 0.25, kMaxCanopyCell = 2.0;
// Local-maximum window radius: 1 + 0.05 h m (crowns widen with height), at most 3 m: the seeds of
// the crowns. Two seeds are one crown unless the lower stands more than min(kTopDip x its height,
// kTopDipMax) above the highest pass between them (flood_crowns). kTopDip: 0.10-0.20 give the same
// shares on the synthetic ALS plots of seeds 1-8 (every tree >= 94 % of its points, 157-160 of
// 160 found); 0.15 is the middle. kTopDipMax: tall trees with small crowns, a 1.5 m dip is two.
constexpr double kTopWindowBase = 1.0, kTopWindowSlope = 0.05, kTopWindowMax = 3.0;
constexpr double kTopDip = 0.15, kTopDipMax = 1.5;
constexpr double kMinCanopy = 0.5;  // m: lower canopy cells belong to no crown
// Stems: a band cluster fills >= kStemFillSlices of kStemSlices height slices and has at least
// kMinStemPoints points. Wide clusters (a stem with a branch) are retried on the lowest
// kStemRetryBand metres of the band.
constexpr int kStemSlices = 5, kStemFillSlices = 4;
constexpr std::size_t kMinStemPoints = 10;
constexpr double kStemRetryBand = 0.4;
// DBH slice around breast height (1.3 m) and its RANSAC circle fit.
constexpr double kBreastHeight = 1.3, kDbhHalfSlice = 0.1;
constexpr int kCircleIterations = 200;
constexpr std::size_t kMinCirclePoints = 8;
constexpr double kMinCircleInlierShare = 0.5;
// Auto mode is terrestrial when stems are seen for at least this share of the canopy tops.
constexpr double kAutoStemShare = 0.25;

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

struct Grid {
  double x0 = 0, y0 = 0, cell = 1;
  int nx = 1, ny = 1;
  std::vector<float> v;
  std::size_t size() const { return v.size(); }
  std::size_t at(int ix, int iy) const { return static_cast<std::size_t>(iy) * static_cast<std::size_t>(nx) + static_cast<std::size_t>(ix); }
  int col(double x) const { return std::clamp(static_cast<int>(std::floor((x - x0) / cell)), 0, nx - 1); }
  int row(double y) const { return std::clamp(static_cast<int>(std::floor((y - y0) / cell)), 0, ny - 1); }
  std::size_t index(const Eigen::Vector3f& p) const { return at(col(p.x()), row(p.y())); }
  double cx(int ix) const { return x0 + (ix + 0.5) * cell; }
  double cy(int iy) const { return y0 + (iy + 0.5) * cell; }
  // Bilinear between cell centres (clamped at the border). All cells must be finite.
  double sample(double x, double y) const {
    const double fx = std::clamp((x - x0) / cell - 0.5, 0.0, nx - 1.0), fy = std::clamp((y - y0) / cell - 0.5, 0.0, ny - 1.0);
    const int ix = std::min(static_cast<int>(fx), nx - 1), iy = std::min(static_cast<int>(fy), ny - 1);
    const int jx = std::min(ix + 1, nx - 1), jy = std::min(iy + 1, ny - 1);
    const double ax = fx - ix, ay = fy - iy;
    return (1 - ay) * ((1 - ax) * v[at(ix, iy)] + ax * v[at(jx, iy)]) + ay * ((1 - ax) * v[at(ix, jy)] + ax * v[at(jx, jy)]);
  }
};

Grid make_grid(const Aabb3f& box, double cell, float fill) {
  Grid g;
  g.cell = cell;
  g.x0 = box.min().x();
  g.y0 = box.min().y();
  g.nx = std::max(1, static_cast<int>(std::ceil((box.max().x() - g.x0) / cell + 1e-9)));
  g.ny = std::max(1, static_cast<int>(std::ceil((box.max().y() - g.y0) / cell + 1e-9)));
  g.v.assign(static_cast<std::size_t>(g.nx) * static_cast<std::size_t>(g.ny), fill);
  return g;
}

// Separable min (or max) filter over a (2w+1)^2 window, NaN cells ignored (NaN if all are).
Grid window_filter(const Grid& in, int w, bool take_min) {
  const auto better = [take_min](float a, float b) {
    if (std::isnan(a)) return b;
    if (std::isnan(b)) return a;
    return take_min ? std::min(a, b) : std::max(a, b);
  };
  Grid tmp = in, out = in;
  for (int iy = 0; iy < in.ny; ++iy) {
    for (int ix = 0; ix < in.nx; ++ix) {
      float r = kNan;
      for (int k = std::max(0, ix - w); k <= std::min(in.nx - 1, ix + w); ++k) r = better(r, in.v[in.at(k, iy)]);
      tmp.v[in.at(ix, iy)] = r;
    }
  }
  for (int iy = 0; iy < in.ny; ++iy) {
    for (int ix = 0; ix < in.nx; ++ix) {
      float r = kNan;
      for (int k = std::max(0, iy - w); k <= std::min(in.ny - 1, iy + w); ++k) r = better(r, tmp.v[in.at(ix, k)]);
      out.v[in.at(ix, iy)] = r;
    }
  }
  return out;
}

// Fills NaN cells with the mean of their finite 8-neighbours, layer by layer from the known ones.
void fill_holes(Grid& g) {
  for (;;) {
    std::vector<std::pair<std::size_t, float>> fills;
    for (int iy = 0; iy < g.ny; ++iy) {
      for (int ix = 0; ix < g.nx; ++ix) {
        if (!std::isnan(g.v[g.at(ix, iy)])) continue;
        double sum = 0;
        int n = 0;
        for (int dy = -1; dy <= 1; ++dy) {
          for (int dx = -1; dx <= 1; ++dx) {
            const int x = ix + dx, y = iy + dy;
            if (x < 0 || y < 0 || x >= g.nx || y >= g.ny) continue;
            const float z = g.v[g.at(x, y)];
            if (!std::isnan(z)) sum += z, ++n;
          }
        }
        if (n > 0) fills.emplace_back(g.at(ix, iy), static_cast<float>(sum / n));
      }
    }
    if (fills.empty()) return;
    for (const auto& [i, z] : fills) g.v[i] = z;
  }
}

// 3 x 3 binomial smoothing (weights 1 2 1 per axis), border cells averaged over what exists.
Grid smooth(const Grid& g) {
  Grid out = g;
  static constexpr double w[3] = {1, 2, 1};
  for (int iy = 0; iy < g.ny; ++iy) {
    for (int ix = 0; ix < g.nx; ++ix) {
      double sum = 0, ws = 0;
      for (int dy = -1; dy <= 1; ++dy) {
        for (int dx = -1; dx <= 1; ++dx) {
          const int x = ix + dx, y = iy + dy;
          if (x < 0 || y < 0 || x >= g.nx || y >= g.ny) continue;
          const double k = w[dx + 1] * w[dy + 1];
          sum += k * g.v[g.at(x, y)];
          ws += k;
        }
      }
      out.v[g.at(ix, iy)] = static_cast<float>(sum / ws);
    }
  }
  return out;
}

double xy_area(const Aabb3f& box) {
  return std::max(1e-6, static_cast<double>(box.max().x() - box.min().x())) *
         std::max(1e-6, static_cast<double>(box.max().y() - box.min().y()));
}

// The ground surface (progressive morphological filter, header comment).
Grid ground_surface(const std::vector<Eigen::Vector3f>& pts, const Aabb3f& box, const SegmentOptions& o,
                    const std::string& source, double& share) {
  const double density = static_cast<double>(pts.size()) / xy_area(box);
  const double cell = std::clamp(std::sqrt(kGroundPointsPerCell / density), kMinGroundCell, kMaxGroundCell);
  Grid zmin = make_grid(box, cell, kNan);
  for (const auto& p : pts) {
    float& z = zmin.v[zmin.index(p)];
    if (std::isnan(z) || p.z() < z) z = p.z();
  }
  std::size_t occupied = 0;
  for (float z : zmin.v) occupied += !std::isnan(z);
  std::vector<bool> ground(zmin.size());
  for (std::size_t i = 0; i < zmin.size(); ++i) ground[i] = !std::isnan(zmin.v[i]);
  Grid surface = zmin;
  for (int w = 1; (2 * w + 1) * cell <= o.ground_max_window || w == 1; w *= 2) {
    const Grid opened = window_filter(window_filter(surface, w, true), w, false);
    const double dh = o.ground_step + o.ground_slope * w * cell;
    for (std::size_t i = 0; i < surface.size(); ++i) {
      if (!std::isnan(surface.v[i]) && surface.v[i] - opened.v[i] > dh) ground[i] = false;
    }
    surface = opened;
  }
  Grid g = make_grid(box, cell, kNan);
  g.x0 = zmin.x0;
  g.y0 = zmin.y0;
  std::size_t kept = 0;
  for (std::size_t i = 0; i < g.size(); ++i) {
    if (ground[i]) g.v[i] = zmin.v[i], ++kept;
  }
  share = occupied ? static_cast<double>(kept) / static_cast<double>(occupied) : 0.0;
  if (kept < kMinGroundCells || static_cast<double>(kept) < kMinGroundShare * static_cast<double>(occupied)) {
    throw InputError(source, "no ground found (" + std::to_string(kept) + " of " + std::to_string(occupied) +
                                 " grid cells look like ground): segment needs a plot scan with its ground, Z up");
  }
  fill_holes(g);
  return smooth(g);
}

struct Stem {
  Eigen::Vector2d centre = Eigen::Vector2d::Zero();
  std::vector<std::uint32_t> points;  // indices into the non-ground set
  double dbh = std::numeric_limits<double>::quiet_NaN();
};

// Circle through three points; false when (nearly) collinear.
bool circle3(const Eigen::Vector2d& a, const Eigen::Vector2d& b, const Eigen::Vector2d& c, Eigen::Vector2d& centre, double& r) {
  const double d = 2 * (a.x() * (b.y() - c.y()) + b.x() * (c.y() - a.y()) + c.x() * (a.y() - b.y()));
  if (std::abs(d) < 1e-12) return false;
  const double a2 = a.squaredNorm(), b2 = b.squaredNorm(), c2 = c.squaredNorm();
  centre = {(a2 * (b.y() - c.y()) + b2 * (c.y() - a.y()) + c2 * (a.y() - b.y())) / d,
            (a2 * (c.x() - b.x()) + b2 * (a.x() - c.x()) + c2 * (b.x() - a.x())) / d};
  r = (a - centre).norm();
  return true;
}

// RANSAC circle (inlier band 1 cm + 10 % of the radius), refined by the algebraic least-squares
// fit of Kasa (1976) on the inliers. Empty when the slice shows no circle.
std::optional<std::pair<Eigen::Vector2d, double>> fit_circle(const std::vector<Eigen::Vector2d>& xy, double max_r, Rng& rng) {
  if (xy.size() < kMinCirclePoints) return std::nullopt;
  const auto band = [](double r) { return 0.01 + 0.1 * r; };
  std::size_t best = 0;
  Eigen::Vector2d bc;
  double br = 0;
  for (int it = 0; it < kCircleIterations; ++it) {
    const auto i = rng.below(xy.size()), j = rng.below(xy.size()), k = rng.below(xy.size());
    if (i == j || j == k || i == k) continue;
    Eigen::Vector2d c;
    double r = 0;
    if (!circle3(xy[i], xy[j], xy[k], c, r) || r > max_r || r < 0.01) continue;
    std::size_t n = 0;
    for (const auto& p : xy) n += std::abs((p - c).norm() - r) < band(r);
    if (n > best) best = n, bc = c, br = r;
  }
  if (best < std::max(kMinCirclePoints, static_cast<std::size_t>(kMinCircleInlierShare * static_cast<double>(xy.size())))) {
    return std::nullopt;
  }
  // Kasa: x^2 + y^2 + D x + E y + F = 0, linear least squares (centred for conditioning).
  Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  for (const auto& p0 : xy) {
    if (std::abs((p0 - bc).norm() - br) >= band(br)) continue;
    const Eigen::Vector2d p = p0 - bc;
    const Eigen::Vector3d row(p.x(), p.y(), 1.0);
    A += row * row.transpose();
    b -= row * p.squaredNorm();
  }
  const Eigen::Vector3d s = A.ldlt().solve(b);
  const Eigen::Vector2d c = bc + Eigen::Vector2d(-s.x() / 2, -s.y() / 2);
  const double r2 = s.x() * s.x() / 4 + s.y() * s.y() / 4 - s.z();
  if (!(r2 > 0) || !std::isfinite(r2) || std::sqrt(r2) > max_r) return std::make_pair(bc, br);
  return std::make_pair(c, std::sqrt(r2));
}

// Single-linkage clusters of `idx` (points within `link`), in order of their first point.
std::vector<std::vector<std::uint32_t>> clusters(const std::vector<Eigen::Vector3f>& pts, const std::vector<std::uint32_t>& idx,
                                                 double link) {
  std::vector<Eigen::Vector3f> sub(idx.size());
  for (std::size_t i = 0; i < idx.size(); ++i) sub[i] = pts[idx[i]];
  std::vector<std::vector<std::uint32_t>> out;
  if (sub.empty()) return out;
  KdTree tree(sub);
  UnionFind uf(sub.size());
  std::vector<KdTree::Match> m;
  for (std::uint32_t i = 0; i < sub.size(); ++i) {
    tree.radius(sub[i], static_cast<float>(link), m, false);
    for (const auto& [j, d] : m) uf.unite(i, j);
  }
  std::unordered_map<std::uint32_t, std::size_t> slot;
  for (std::uint32_t i = 0; i < sub.size(); ++i) {
    const auto [it, fresh] = slot.emplace(uf.find(i), out.size());
    if (fresh) out.emplace_back();
    out[it->second].push_back(idx[i]);
  }
  return out;
}

// Stems among the points of `idx` whose heights lie in [lo, hi] (header comment).
void find_stems(const std::vector<Eigen::Vector3f>& pts, const std::vector<float>& h, const std::vector<std::uint32_t>& idx,
                double lo, double hi, const SegmentOptions& o, bool retry, std::vector<Stem>& stems) {
  std::vector<std::uint32_t> band;
  for (std::uint32_t i : idx) {
    if (h[i] >= lo && h[i] <= hi) band.push_back(i);
  }
  for (auto& c : clusters(pts, band, o.stem_link)) {
    if (c.size() < kMinStemPoints) continue;
    Eigen::Vector2f mn = pts[c[0]].head<2>(), mx = mn;
    std::vector<bool> slice(kStemSlices, false);
    Eigen::Vector2d sum = Eigen::Vector2d::Zero();
    for (std::uint32_t i : c) {
      mn = mn.cwiseMin(pts[i].head<2>());
      mx = mx.cwiseMax(pts[i].head<2>());
      slice[static_cast<std::size_t>(std::clamp(static_cast<int>((h[i] - lo) / (hi - lo) * kStemSlices), 0, kStemSlices - 1))] = true;
      sum += pts[i].head<2>().cast<double>();
    }
    const double width = (mx - mn).maxCoeff();
    if (width > o.max_stem_width) {
      if (retry) find_stems(pts, h, c, lo, lo + kStemRetryBand, o, false, stems);
      continue;
    }
    if (std::count(slice.begin(), slice.end(), true) < kStemFillSlices) continue;
    Stem s;
    s.centre = sum / static_cast<double>(c.size());
    s.points = std::move(c);
    stems.push_back(std::move(s));
  }
}

// Canopy tops as cell indices of `chm` (header comment), highest first.
std::vector<std::size_t> canopy_tops(const Grid& chm, const SegmentOptions& o) {
  std::vector<std::size_t> tops;
  for (int iy = 0; iy < chm.ny; ++iy) {
    for (int ix = 0; ix < chm.nx; ++ix) {
      const std::size_t c = chm.at(ix, iy);
      const float z = chm.v[c];
      if (z < o.min_tree_height) continue;
      const double r = std::min(kTopWindowMax, kTopWindowBase + kTopWindowSlope * z);
      const int w = std::max(1, static_cast<int>(std::round(r / chm.cell)));
      bool top = true;
      for (int dy = -w; dy <= w && top; ++dy) {
        for (int dx = -w; dx <= w; ++dx) {
          const int x = ix + dx, y = iy + dy;
          if ((dx == 0 && dy == 0) || x < 0 || y < 0 || x >= chm.nx || y >= chm.ny) continue;
          if ((dx * dx + dy * dy) * chm.cell * chm.cell > r * r) continue;
          const std::size_t n = chm.at(x, y);
          // Plateaus: the first cell in index order is the top.
          if (chm.v[n] > z || (chm.v[n] == z && n < c)) {
            top = false;
            break;
          }
        }
      }
      if (top) tops.push_back(c);
    }
  }
  std::stable_sort(tops.begin(), tops.end(), [&](std::size_t a, std::size_t b) { return chm.v[a] > chm.v[b]; });
  return tops;
}

// Crowns from the tops by flooding the canopy, highest cells first (a marker-controlled
// watershed), with persistence-based merging (ToMATo, Chazal et al. 2013): where two crowns first
// touch, at their highest pass, the one with the lower top joins the other unless its top stands
// more than min(kTopDip x its height, kTopDipMax) above that pass. Unlike a dip measured on the
// straight line between two tops, the pass does not see a gap inside one crown that the crown
// grows around. cell_top: the seed top of each cell's region (-1: no crown); group: the root top
// (the highest of its crown) of each top.
struct Crowns {
  std::vector<std::int32_t> cell_top;
  std::vector<std::uint32_t> group;
};

Crowns flood_crowns(const Grid& chm, const std::vector<std::size_t>& tops) {
  Crowns r;
  r.cell_top.assign(chm.size(), -1);
  UnionFind uf(tops.size());  // unite() roots the smaller index: tops are sorted, the higher top
  using Item = std::tuple<float, std::int64_t, std::size_t>;  // height, -order (first in wins ties), cell
  std::priority_queue<Item> heap;
  std::int64_t order = 0;
  for (std::uint32_t a = 0; a < tops.size(); ++a) {
    r.cell_top[tops[a]] = static_cast<std::int32_t>(a);
    heap.emplace(chm.v[tops[a]], -(order++), tops[a]);
  }
  while (!heap.empty()) {
    const auto [z, ord, c] = heap.top();
    heap.pop();
    const std::int32_t tc = r.cell_top[c];
    const int ix = static_cast<int>(c % chm.nx), iy = static_cast<int>(c / chm.nx);
    for (int dy = -1; dy <= 1; ++dy) {
      for (int dx = -1; dx <= 1; ++dx) {
        const int x = ix + dx, y = iy + dy;
        if (x < 0 || y < 0 || x >= chm.nx || y >= chm.ny) continue;
        const std::size_t m = chm.at(x, y);
        if (chm.v[m] < kMinCanopy) continue;
        if (r.cell_top[m] < 0) {
          r.cell_top[m] = tc;
          heap.emplace(chm.v[m], -(order++), m);
          continue;
        }
        const std::uint32_t ra = uf.find(static_cast<std::uint32_t>(tc)), rb = uf.find(static_cast<std::uint32_t>(r.cell_top[m]));
        if (ra == rb) continue;
        const double lower = std::min(chm.v[tops[ra]], chm.v[tops[rb]]);
        const double pass = std::min(z, chm.v[m]);
        if (lower - pass <= std::min(kTopDip * lower, kTopDipMax)) uf.unite(ra, rb);
      }
    }
  }
  r.group.resize(tops.size());
  for (std::uint32_t a = 0; a < tops.size(); ++a) r.group[a] = uf.find(a);
  return r;
}

}  // namespace

const char* segment_mode_name(SegmentMode mode) noexcept {
  switch (mode) {
    case SegmentMode::Tls: return "tls";
    case SegmentMode::Als: return "als";
    default: return "auto";
  }
}

SegmentMode parse_segment_mode(const std::string& text) {
  if (text == "auto") return SegmentMode::Auto;
  if (text == "tls") return SegmentMode::Tls;
  if (text == "als") return SegmentMode::Als;
  throw InputError("--mode", "'" + text + "' is not auto, tls or als");
}

SegmentResult segment_plot(const PointCloud& cloud, const SegmentOptions& o, const std::string& source, Progress& progress) {
  if (cloud.empty()) throw InputError(source, "the cloud has no points");
  const auto& pts = cloud.positions();
  const std::size_t n = pts.size();
  if (n >= std::numeric_limits<std::uint32_t>::max()) throw InputError(source, "more than 2^32 - 1 points");
  SegmentResult res;
  res.labels.assign(n, 0);
  res.height.assign(n, 0.0f);
  const Aabb3f box = cloud.bounds();

  // Ground.
  auto t0 = std::chrono::steady_clock::now();
  progress.begin("segment: ground");
  const Grid ground = ground_surface(pts, box, o, source, res.ground_cell_share);
  res.ground_cell = ground.cell;
  std::vector<std::uint32_t> above;  // non-ground point indices
  for (std::size_t i = 0; i < n; ++i) {
    res.height[i] = static_cast<float>(pts[i].z() - ground.sample(pts[i].x(), pts[i].y()));
    if (res.height[i] < o.ground_band) {
      res.labels[i] = -1;
      ++res.ground_points;
    } else {
      above.push_back(static_cast<std::uint32_t>(i));
    }
  }
  progress.end();
  res.stage_seconds.emplace_back("ground", seconds_since(t0));
  if (above.empty()) throw InputError(source, "no points above the ground: no trees to segment");

  // Stems and canopy tops.
  t0 = std::chrono::steady_clock::now();
  progress.begin("segment: stems and canopy tops");
  std::vector<Stem> stems;
  if (o.mode != SegmentMode::Als) find_stems(pts, res.height, above, o.stem_band_low, o.stem_band_high, o, true, stems);
  // Stems closer than min_stem_distance are one tree: the group keeps the first stem's fit.
  {
    UnionFind uf(stems.size());
    for (std::uint32_t a = 0; a < stems.size(); ++a) {
      for (std::uint32_t b = a + 1; b < stems.size(); ++b) {
        if ((stems[a].centre - stems[b].centre).norm() < o.min_stem_distance) uf.unite(a, b);
      }
    }
    std::vector<Stem> merged;
    std::map<std::uint32_t, std::size_t> slot;
    for (std::uint32_t a = 0; a < stems.size(); ++a) {
      const auto [it, fresh] = slot.emplace(uf.find(a), merged.size());
      if (fresh) {
        merged.push_back(std::move(stems[a]));
      } else {
        auto& m = merged[it->second];
        m.points.insert(m.points.end(), stems[a].points.begin(), stems[a].points.end());
      }
    }
    stems = std::move(merged);
  }
  res.stems_found = stems.size();

  const double density = static_cast<double>(n) / xy_area(box);
  Grid chm = make_grid(box, std::clamp(std::sqrt(kCanopyPointsPerCell / density), kMinCanopyCell, kMaxCanopyCell), kNan);
  std::vector<std::size_t> tops;
  Crowns crowns;
  if (o.mode != SegmentMode::Tls) {
    for (std::uint32_t i : above) {
      float& z = chm.v[chm.index(pts[i])];
      if (std::isnan(z) || res.height[i] > z) z = res.height[i];
    }
    // Holes (cells with no return above the ground) take the highest neighbour once, then 0.
    const Grid closed = window_filter(chm, 1, false);
    for (std::size_t c = 0; c < chm.size(); ++c) {
      if (std::isnan(chm.v[c])) chm.v[c] = std::isnan(closed.v[c]) ? 0.0f : closed.v[c];
    }
    chm = smooth(chm);
    tops = canopy_tops(chm, o);
    crowns = flood_crowns(chm, tops);
    const std::vector<std::uint32_t>& g = crowns.group;
    res.tops_found = static_cast<std::size_t>(std::count_if(g.begin(), g.end(), [i = std::uint32_t{0}](std::uint32_t x) mutable { return x == i++; }));
  }
  SegmentMode mode = o.mode;
  if (mode == SegmentMode::Auto) {
    mode = !stems.empty() && static_cast<double>(stems.size()) >= kAutoStemShare * static_cast<double>(res.tops_found)
               ? SegmentMode::Tls
               : SegmentMode::Als;
  }
  res.mode = mode;
  progress.end();
  res.stage_seconds.emplace_back(mode == SegmentMode::Tls ? "stems" : "tops", seconds_since(t0));

  t0 = std::chrono::steady_clock::now();
  std::vector<SegmentedTree> trees;
  if (mode == SegmentMode::Tls) {
    if (stems.empty()) throw InputError(source, "no tree stems found 1-2 m above the ground (try --mode als)");
    // Ids by position (x, then y), so they do not depend on the clustering order.
    std::stable_sort(stems.begin(), stems.end(), [](const Stem& a, const Stem& b) {
      return a.centre.x() != b.centre.x() ? a.centre.x() < b.centre.x() : a.centre.y() < b.centre.y();
    });
    Rng rng(o.seed);
    for (std::size_t s = 0; s < stems.size(); ++s) {
      std::vector<Eigen::Vector2d> slice;
      for (std::uint32_t i : stems[s].points) {
        if (std::abs(res.height[i] - kBreastHeight) <= kDbhHalfSlice) slice.push_back(pts[i].head<2>().cast<double>());
      }
      Rng r = rng.split();
      if (const auto c = fit_circle(slice, o.max_stem_width / 2, r)) {
        stems[s].centre = c->first;
        stems[s].dbh = 2 * c->second;
      }
      SegmentedTree t;
      t.id = static_cast<int>(s + 1);
      t.position = stems[s].centre;
      t.dbh = stems[s].dbh;
      t.stem = true;
      trees.push_back(t);
    }
    // Multi-source Dijkstra over the k-NN graph of the non-ground points.
    progress.begin("segment: growing trees from the stems", above.size());
    std::vector<Eigen::Vector3f> sub(above.size());
    for (std::size_t i = 0; i < above.size(); ++i) sub[i] = pts[above[i]];
    KdTree tree(sub);
    const std::size_t k = static_cast<std::size_t>(std::max(1, o.graph_k));
    std::vector<std::uint32_t> nbr(sub.size() * k, std::numeric_limits<std::uint32_t>::max());
    std::vector<float> len(sub.size() * k, 0.0f);
    const float max_sq = static_cast<float>(o.max_edge * o.max_edge);
    tree.for_each_knn(k, [&](std::uint32_t i, const std::uint32_t* idx, const float* d2, std::size_t count) {
      for (std::size_t j = 0; j < count; ++j) {
        if (d2[j] > max_sq) break;
        nbr[i * k + j] = idx[j];
        len[i * k + j] = std::sqrt(d2[j]);
      }
    });
    std::vector<std::uint32_t> local(n, std::numeric_limits<std::uint32_t>::max());
    for (std::uint32_t i = 0; i < above.size(); ++i) local[above[i]] = i;
    std::vector<float> dist(sub.size(), std::numeric_limits<float>::infinity());
    std::vector<std::int32_t> lab(sub.size(), 0);
    using Item = std::pair<float, std::uint32_t>;
    std::priority_queue<Item, std::vector<Item>, std::greater<>> heap;
    for (std::size_t s = 0; s < stems.size(); ++s) {
      for (std::uint32_t i : stems[s].points) {
        const std::uint32_t l = local[i];
        if (dist[l] == 0.0f) continue;  // merged stems can list a point once only anyway
        dist[l] = 0.0f;
        lab[l] = static_cast<std::int32_t>(s + 1);
        heap.emplace(0.0f, l);
      }
    }
    while (!heap.empty()) {
      const auto [d, u] = heap.top();
      heap.pop();
      if (d > dist[u]) continue;
      for (std::size_t j = 0; j < k; ++j) {
        const std::uint32_t v = nbr[u * k + j];
        if (v == std::numeric_limits<std::uint32_t>::max()) break;
        const float nd = d + len[u * k + j];
        if (nd < dist[v]) {
          dist[v] = nd;
          lab[v] = lab[u];
          heap.emplace(nd, v);
        }
      }
    }
    // Groups the graph did not reach: each joins the tree of the reached point nearest to it.
    std::vector<std::uint32_t> reached, unreached;
    for (std::uint32_t i = 0; i < sub.size(); ++i) (lab[i] > 0 ? reached : unreached).push_back(i);
    if (!unreached.empty() && !reached.empty()) {
      std::vector<Eigen::Vector3f> rp(reached.size());
      for (std::size_t i = 0; i < reached.size(); ++i) rp[i] = sub[reached[i]];
      KdTree rtree(rp);
      UnionFind uf(sub.size());
      for (std::uint32_t u : unreached) {
        for (std::size_t j = 0; j < k; ++j) {
          const std::uint32_t v = nbr[u * k + j];
          if (v == std::numeric_limits<std::uint32_t>::max()) break;
          if (lab[v] == 0) uf.unite(u, v);
        }
      }
      std::unordered_map<std::uint32_t, std::pair<float, std::int32_t>> best;  // component -> (distance^2, tree)
      for (std::uint32_t u : unreached) {
        const auto [ri, d2] = rtree.nearest(sub[u]);
        auto [it, fresh] = best.emplace(uf.find(u), std::make_pair(d2, lab[reached[ri]]));
        if (!fresh && d2 < it->second.first) it->second = {d2, lab[reached[ri]]};
      }
      const float attach_sq = static_cast<float>(o.attach_distance * o.attach_distance);
      for (std::uint32_t u : unreached) {
        const auto& b = best.at(uf.find(u));
        if (b.first <= attach_sq) lab[u] = b.second;
      }
    }
    for (std::uint32_t i = 0; i < sub.size(); ++i) res.labels[above[i]] = lab[i];
    progress.end();
  } else {
    if (tops.empty()) throw InputError(source, "no canopy tops at least " + std::to_string(o.min_tree_height) + " m high: no trees");
    progress.begin("segment: growing crowns from the tops");
    // Ids: groups in the order of their highest top, then by position as in the stem case.
    std::vector<std::size_t> roots;
    for (std::uint32_t a = 0; a < tops.size(); ++a) {
      if (crowns.group[a] == a) roots.push_back(a);
    }
    std::stable_sort(roots.begin(), roots.end(), [&](std::size_t a, std::size_t b) {
      const double xa = chm.cx(static_cast<int>(tops[a] % chm.nx)), xb = chm.cx(static_cast<int>(tops[b] % chm.nx));
      const double ya = chm.cy(static_cast<int>(tops[a] / chm.nx)), yb = chm.cy(static_cast<int>(tops[b] / chm.nx));
      return xa != xb ? xa < xb : ya < yb;
    });
    std::vector<std::int32_t> root_label(tops.size(), 0);
    for (std::size_t r = 0; r < roots.size(); ++r) {
      root_label[roots[r]] = static_cast<std::int32_t>(r + 1);
      SegmentedTree t;
      t.id = static_cast<int>(r + 1);
      t.position = {chm.cx(static_cast<int>(tops[roots[r]] % chm.nx)), chm.cy(static_cast<int>(tops[roots[r]] / chm.nx))};
      trees.push_back(t);
    }
    // Each cell takes the crown of its region (flood_crowns: the watershed with its merges).
    std::vector<std::int32_t> cell_label(chm.size(), 0);
    for (std::size_t c = 0; c < chm.size(); ++c) {
      const std::int32_t t = crowns.cell_top[c];
      if (t >= 0) cell_label[c] = root_label[crowns.group[static_cast<std::size_t>(t)]];
    }
    for (std::uint32_t i : above) res.labels[i] = cell_label[chm.index(pts[i])];
    progress.end();
  }
  res.stage_seconds.emplace_back("assign", seconds_since(t0));

  // Per-tree figures; trees left without points are dropped and the ids closed up.
  std::vector<std::size_t> count(trees.size() + 1, 0);
  std::vector<double> top(trees.size() + 1, 0.0);
  for (std::size_t i = 0; i < n; ++i) {
    const auto l = res.labels[i];
    if (l > 0) ++count[static_cast<std::size_t>(l)], top[static_cast<std::size_t>(l)] = std::max(top[static_cast<std::size_t>(l)], static_cast<double>(res.height[i]));
    else if (l == 0) ++res.unassigned_points;
  }
  std::vector<std::int32_t> remap(trees.size() + 1, 0);
  for (std::size_t t = 0; t < trees.size(); ++t) {
    if (count[t + 1] == 0) continue;
    SegmentedTree tr = trees[t];
    tr.id = static_cast<int>(res.trees.size() + 1);
    tr.points = count[t + 1];
    tr.height = top[t + 1];
    tr.ground_z = ground.sample(tr.position.x(), tr.position.y());
    remap[t + 1] = tr.id;
    res.trees.push_back(tr);
  }
  for (auto& l : res.labels) {
    if (l > 0) l = remap[static_cast<std::size_t>(l)];
  }
  return res;
}

SegmentScore score_segmentation(const std::vector<std::int32_t>& truth, const std::vector<std::int32_t>& predicted) {
  if (truth.size() != predicted.size()) {
    throw InputError("score", "truth has " + std::to_string(truth.size()) + " labels, the segmentation " +
                                  std::to_string(predicted.size()));
  }
  std::map<std::int32_t, std::size_t> true_size;
  std::map<std::int32_t, std::size_t> pred_size;
  std::map<std::pair<std::int32_t, std::int32_t>, std::size_t> shared;
  for (std::size_t i = 0; i < truth.size(); ++i) {
    if (truth[i] > 0) ++true_size[truth[i]];
    if (predicted[i] > 0) ++pred_size[predicted[i]];
    if (truth[i] > 0 && predicted[i] > 0) ++shared[{truth[i], predicted[i]}];
  }
  std::vector<std::pair<std::size_t, std::pair<std::int32_t, std::int32_t>>> pairs;
  for (const auto& [k, c] : shared) pairs.emplace_back(c, k);
  std::stable_sort(pairs.begin(), pairs.end(), [](const auto& a, const auto& b) { return a.first > b.first; });
  std::map<std::int32_t, std::size_t> match;  // truth -> shared points
  std::map<std::int32_t, bool> used;
  for (const auto& [c, k] : pairs) {
    if (match.count(k.first) || used[k.second]) continue;
    match[k.first] = c;
    used[k.second] = true;
  }
  SegmentScore s;
  s.true_trees = true_size.size();
  s.predicted_trees = pred_size.size();
  double sum = 0;
  s.min_point_share = 1.0;
  for (const auto& [t, size] : true_size) {
    const auto it = match.find(t);
    const double share = it == match.end() ? 0.0 : static_cast<double>(it->second) / static_cast<double>(size);
    s.point_share.push_back(share);
    if (share >= 0.5) {
      ++s.found;
      sum += share;
      s.min_point_share = std::min(s.min_point_share, share);
    }
  }
  if (s.found == 0) s.min_point_share = 0.0;
  s.found_share = s.true_trees ? static_cast<double>(s.found) / static_cast<double>(s.true_trees) : 0.0;
  s.mean_point_share = s.found ? sum / static_cast<double>(s.found) : 0.0;
  return s;
}

}  // namespace treerecon
