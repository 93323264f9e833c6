#include "treerecon/cloud/trees.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "treerecon/cloud/filters.h"
#include "treerecon/cloud/ground.h"
#include "treerecon/cloud/kd_tree.h"
#include "treerecon/core/union_find.h"

namespace treerecon {

namespace {

// Trunks: the band where stems are bare in most stands, above ground clutter and below crowns.
constexpr double kBandLow = 1.0;       // m above the ground
constexpr double kBandHigh = 2.0;      // m
constexpr double kStemBelowLow = 0.3;  // m: the stem must show again between this and kBandLow
constexpr double kBelowMargin = 0.3;   // m around a trunk's footprint for the stem below
constexpr std::size_t kMinBelowPoints = 5;
constexpr double kMaxTrunkWidth = 1.2;  // m: wider clusters are crowns, shrubs or walls
constexpr std::size_t kMinTrunkPoints = 10;
constexpr int kBandSlices = 4;  // a trunk fills at least kMinFilledSlices of them
constexpr int kMinFilledSlices = 3;
constexpr double kLinkSpacings = 4.0;  // horizontal link of band points, in spacings ...
constexpr double kMinLink = 0.05, kMaxLink = 0.3;  // ... clamped (m)
constexpr double kForkDistance = 1.25;  // m: trunks closer than this are one tree's forks
// Crowns.
constexpr double kChmCell = 1.0;         // m
constexpr int kTopWindow = 2;            // cells each side: a top is the highest of 5 x 5
constexpr double kMinTopShare = 0.5;     // of the tallest top's height
constexpr double kMinTopHeight = 2.0;    // m above the ground
constexpr double kCrownDipShare = 0.25;  // a dip deeper than this share of the lower top separates
constexpr double kProfileStep = 0.5;     // m between canopy samples along a line of two tops
constexpr double kLowQuantile = 0.0005;  // the ground without a plane: this quantile of heights
// Lower clouds are one small tree (or not in metres, like normalised Y-up photogrammetry read
// as Z-up): a trunk band 1-2 m up means nothing there.
constexpr double kMinStandHeight = 3.0;  // m of vertical extent

struct Heights {
  std::vector<double> h;  // per point, above the ground
};

Heights heights_above_ground(const PointCloud& cloud, std::uint64_t seed) {
  const auto& pts = cloud.positions();
  Heights out;
  out.h.resize(pts.size());
  const KdTree tree(pts);
  const double spacing = estimate_spacing(tree, 2000, seed);
  if (spacing > 0) {
    GroundOptions go;
    go.spacing = spacing;
    go.seed = seed;
    std::vector<bool> keep(pts.size(), true);
    const GroundResult g = remove_ground(pts, go, keep);
    if (g.found) {
      for (std::size_t i = 0; i < pts.size(); ++i)
        out.h[i] = g.normal.dot(pts[i].cast<double>()) + g.offset;
      return out;
    }
  }
  std::vector<float> z(pts.size());
  for (std::size_t i = 0; i < pts.size(); ++i) z[i] = pts[i].z();
  const auto k = static_cast<std::ptrdiff_t>(kLowQuantile * static_cast<double>(z.size()));
  std::nth_element(z.begin(), z.begin() + k, z.end());
  const double low = z[static_cast<std::size_t>(k)];
  for (std::size_t i = 0; i < pts.size(); ++i) out.h[i] = pts[i].z() - low;
  return out;
}

std::vector<Eigen::Vector2d> find_trunks(const PointCloud& cloud, const Heights& hg,
                                         std::uint64_t seed) {
  const auto& pts = cloud.positions();
  std::vector<Eigen::Vector3f> band;
  std::vector<double> band_h;
  std::vector<std::size_t> below;
  for (std::size_t i = 0; i < pts.size(); ++i) {
    if (hg.h[i] >= kBandLow && hg.h[i] < kBandHigh) {
      band.emplace_back(pts[i].x(), pts[i].y(), 0.0f);  // flattened: clustered horizontally
      band_h.push_back(hg.h[i]);
    } else if (hg.h[i] >= kStemBelowLow && hg.h[i] < kBandLow) {
      below.push_back(i);
    }
  }
  if (band.size() < kMinTrunkPoints) return {};
  const KdTree band_tree(band);
  const double spacing = estimate_spacing(band_tree, 2000, seed);
  const double link = std::clamp(kLinkSpacings * spacing, kMinLink, kMaxLink);
  const std::vector<std::int32_t> label =
      grid_cluster_labels(band, link, std::vector<bool>(band.size(), true));
  std::int32_t n = 0;
  for (std::int32_t l : label) n = std::max(n, l + 1);
  struct Cluster {
    Eigen::Vector2d lo{std::numeric_limits<double>::infinity(),
                       std::numeric_limits<double>::infinity()};
    Eigen::Vector2d hi = -lo;
    Eigen::Vector2d sum = Eigen::Vector2d::Zero();
    std::size_t points = 0;
    int slices = 0;  // bit mask of filled height slices
  };
  std::vector<Cluster> cl(static_cast<std::size_t>(n));
  for (std::size_t i = 0; i < band.size(); ++i) {
    Cluster& c = cl[static_cast<std::size_t>(label[i])];
    const Eigen::Vector2d p(band[i].x(), band[i].y());
    c.lo = c.lo.cwiseMin(p);
    c.hi = c.hi.cwiseMax(p);
    c.sum += p;
    ++c.points;
    const int s =
        std::clamp(static_cast<int>((band_h[i] - kBandLow) / (kBandHigh - kBandLow) * kBandSlices),
                   0, kBandSlices - 1);
    c.slices |= 1 << s;
  }
  std::vector<Eigen::Vector2d> trunks;
  for (const Cluster& c : cl) {
    if (c.points < kMinTrunkPoints) continue;
    if ((c.hi - c.lo).maxCoeff() > kMaxTrunkWidth) continue;
    int filled = 0;
    for (int s = 0; s < kBandSlices; ++s) filled += (c.slices >> s) & 1;
    if (filled < kMinFilledSlices) continue;
    const Eigen::Vector2d centre = 0.5 * (c.lo + c.hi);
    const double reach = 0.5 * (c.hi - c.lo).norm() + kBelowMargin;
    std::size_t under = 0;
    for (std::size_t i : below) {
      if ((Eigen::Vector2d(pts[i].x(), pts[i].y()) - centre).norm() <= reach &&
          ++under >= kMinBelowPoints)
        break;
    }
    if (under < kMinBelowPoints) continue;
    trunks.push_back(c.sum / static_cast<double>(c.points));
  }
  // Forks of one tree: trunks closer than kForkDistance are merged (the mean of their centres).
  UnionFind uf(trunks.size());
  for (std::size_t i = 0; i < trunks.size(); ++i) {
    for (std::size_t j = i + 1; j < trunks.size(); ++j) {
      if ((trunks[i] - trunks[j]).norm() < kForkDistance)
        uf.unite(static_cast<std::uint32_t>(i), static_cast<std::uint32_t>(j));
    }
  }
  std::vector<Eigen::Vector2d> merged;
  std::vector<std::size_t> count;
  std::vector<int> slot(trunks.size(), -1);
  for (std::size_t i = 0; i < trunks.size(); ++i) {
    const std::uint32_t r = uf.find(static_cast<std::uint32_t>(i));
    if (slot[r] < 0) {
      slot[r] = static_cast<int>(merged.size());
      merged.emplace_back(Eigen::Vector2d::Zero());
      count.push_back(0);
    }
    merged[static_cast<std::size_t>(slot[r])] += trunks[i];
    ++count[static_cast<std::size_t>(slot[r])];
  }
  for (std::size_t k = 0; k < merged.size(); ++k) merged[k] /= static_cast<double>(count[k]);
  return merged;
}

std::vector<Eigen::Vector2d> find_crowns(const PointCloud& cloud, const Heights& hg) {
  const auto& pts = cloud.positions();
  const Aabb3f box = cloud.bounds();
  const Eigen::Vector2d lo(box.min().x(), box.min().y());
  const int w = static_cast<int>(std::floor((box.max().x() - box.min().x()) / kChmCell)) + 1;
  const int h = static_cast<int>(std::floor((box.max().y() - box.min().y()) / kChmCell)) + 1;
  std::vector<double> chm(static_cast<std::size_t>(w) * static_cast<std::size_t>(h), 0.0);
  auto at = [&](int x, int y) -> double& {
    return chm[static_cast<std::size_t>(y) * static_cast<std::size_t>(w) +
               static_cast<std::size_t>(x)];
  };
  auto cell_of = [&](const Eigen::Vector2d& p) {
    return Eigen::Vector2i(std::clamp(static_cast<int>((p.x() - lo.x()) / kChmCell), 0, w - 1),
                           std::clamp(static_cast<int>((p.y() - lo.y()) / kChmCell), 0, h - 1));
  };
  for (std::size_t i = 0; i < pts.size(); ++i) {
    const Eigen::Vector2i c = cell_of({pts[i].x(), pts[i].y()});
    at(c.x(), c.y()) = std::max(at(c.x(), c.y()), hg.h[i]);
  }
  // Sparse scans leave empty cells inside crowns: fill each from its 3 x 3 neighbours.
  const std::vector<double> raw = chm;
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      if (raw[static_cast<std::size_t>(y) * static_cast<std::size_t>(w) +
              static_cast<std::size_t>(x)] > 0)
        continue;
      double m = 0;
      for (int dy = -1; dy <= 1; ++dy) {
        for (int dx = -1; dx <= 1; ++dx) {
          const int xx = x + dx, yy = y + dy;
          if (xx >= 0 && yy >= 0 && xx < w && yy < h)
            m = std::max(m, raw[static_cast<std::size_t>(yy) * static_cast<std::size_t>(w) +
                                static_cast<std::size_t>(xx)]);
        }
      }
      at(x, y) = m;
    }
  }
  const double tallest = *std::max_element(chm.begin(), chm.end());
  const double min_top = std::max(kMinTopHeight, kMinTopShare * tallest);
  std::vector<Eigen::Vector2i> tops;
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const double v = at(x, y);
      if (v < min_top) continue;
      bool peak = true;
      for (int dy = -kTopWindow; dy <= kTopWindow && peak; ++dy) {
        for (int dx = -kTopWindow; dx <= kTopWindow && peak; ++dx) {
          const int xx = x + dx, yy = y + dy;
          if ((dx == 0 && dy == 0) || xx < 0 || yy < 0 || xx >= w || yy >= h) continue;
          const double u = at(xx, yy);
          // Ties (flat tops): the first cell in raster order is the peak.
          if (u > v || (u == v && (dy < 0 || (dy == 0 && dx < 0)))) peak = false;
        }
      }
      if (peak) tops.emplace_back(x, y);
    }
  }
  auto centre = [&](const Eigen::Vector2i& c) {
    return Eigen::Vector2d(lo.x() + (c.x() + 0.5) * kChmCell, lo.y() + (c.y() + 0.5) * kChmCell);
  };
  UnionFind uf(tops.size());
  for (std::size_t i = 0; i < tops.size(); ++i) {
    for (std::size_t j = i + 1; j < tops.size(); ++j) {
      const Eigen::Vector2d a = centre(tops[i]), b = centre(tops[j]);
      const double lower = std::min(at(tops[i].x(), tops[i].y()), at(tops[j].x(), tops[j].y()));
      const int steps = std::max(1, static_cast<int>(std::ceil((b - a).norm() / kProfileStep)));
      double deepest = lower;
      for (int s = 1; s < steps; ++s) {
        const Eigen::Vector2i c = cell_of(a + (b - a) * (static_cast<double>(s) / steps));
        deepest = std::min(deepest, at(c.x(), c.y()));
      }
      if (lower - deepest <= kCrownDipShare * lower)
        uf.unite(static_cast<std::uint32_t>(i), static_cast<std::uint32_t>(j));
    }
  }
  // One position per crown: its highest top.
  std::vector<int> best(tops.size(), -1);
  for (std::size_t i = 0; i < tops.size(); ++i) {
    const std::uint32_t r = uf.find(static_cast<std::uint32_t>(i));
    if (best[r] < 0 ||
        at(tops[i].x(), tops[i].y()) > at(tops[static_cast<std::size_t>(best[r])].x(),
                                          tops[static_cast<std::size_t>(best[r])].y())) {
      best[r] = static_cast<int>(i);
    }
  }
  std::vector<Eigen::Vector2d> crowns;
  for (std::size_t i = 0; i < tops.size(); ++i) {
    if (uf.find(static_cast<std::uint32_t>(i)) == i)
      crowns.push_back(centre(tops[static_cast<std::size_t>(best[i])]));
  }
  return crowns;
}

}  // namespace

const char* TreeDetection::kind_name() const noexcept {
  switch (kind) {
    case Kind::Trunks:
      return "trunks";
    case Kind::Crowns:
      return "crowns";
    case Kind::None:
      break;
  }
  return "trees";
}

TreeDetection detect_trees(const PointCloud& cloud, std::uint64_t seed) {
  TreeDetection d;
  if (cloud.up() != UpAxis::Z || cloud.size() < kMinTrunkPoints) return d;
  if (cloud.bounds().sizes().z() < kMinStandHeight) return d;
  const Heights hg = heights_above_ground(cloud, seed);
  d.trees = find_trunks(cloud, hg, seed);
  d.kind = TreeDetection::Kind::Trunks;
  if (d.trees.empty()) {
    d.trees = find_crowns(cloud, hg);
    d.kind = d.trees.empty() ? TreeDetection::Kind::None : TreeDetection::Kind::Crowns;
  }
  const Aabb3f box = cloud.bounds();
  const Eigen::Vector2d mid(0.5 * (box.min().x() + box.max().x()),
                            0.5 * (box.min().y() + box.max().y()));
  double best = std::numeric_limits<double>::infinity();
  for (std::size_t k = 0; k < d.trees.size(); ++k) {
    const double dist = (d.trees[k] - mid).norm();
    if (dist < best) {
      best = dist;
      d.nearest_centre = k;
    }
  }
  return d;
}

std::vector<bool> tree_points(const PointCloud& cloud, const TreeDetection& detection,
                              std::size_t index) {
  const auto& pts = cloud.positions();
  std::vector<bool> keep(pts.size(), true);
  if (detection.trees.size() < 2) return keep;
  for (std::size_t i = 0; i < pts.size(); ++i) {
    const Eigen::Vector2d p(pts[i].x(), pts[i].y());
    const double own = (p - detection.trees[index]).squaredNorm();
    for (std::size_t k = 0; k < detection.trees.size() && keep[i]; ++k) {
      if (k != index && (p - detection.trees[k]).squaredNorm() < own) keep[i] = false;
    }
  }
  return keep;
}

}  // namespace treerecon
