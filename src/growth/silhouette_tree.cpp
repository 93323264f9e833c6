// The mask -> tree mechanism: medial axis of the silhouette as wood, blob parts as crown.
#include "treerecon/growth/silhouette_tree.h"

#include <algorithm>
#include <cmath>
#include <deque>
#include <limits>
#include <numeric>

#include "treerecon/core/error.h"
#include "treerecon/core/random.h"

namespace treerecon {

namespace {

// Trunk widths above the root over which the trunk is kept straight (see the foot below).
constexpr double kStraightFootWidths = 1.0;
// A medial radius this many times the thinnest wood below it is a foliage mass, not a limb.
constexpr double kBlobTrunkRatio = 2.0;
constexpr double kMinBlobRadiusPx = 4.0;
// Medial-axis spurs shorter than the radius at their junction (plus this) are boundary noise.
constexpr double kSpurRatio = 1.0;
constexpr double kSpurMinPx = 3.0;
// The trunk width is measured on this band of the silhouette height above the root.
constexpr double kTrunkBandLo = 0.02, kTrunkBandHi = 0.08;
// The lean is read from the trunk's axis between the root and this height fraction.
constexpr double kLeanBand = 0.15;
// A fork this low (part of the height) into branches that rise a tenth of the height as wood
// makes stems, not limbs.
constexpr double kStemForkHeight = 0.25;
// Crown only: no section of the lowest kCrownOnlyBand of the height is this tall for its width.
constexpr double kCrownOnlyBand = 0.25;
constexpr double kCrownOnlyAspect = 0.3;
// Allometry for an added trunk (open-grown broadleaves: stem diameter about a tenth of the crown
// width, Hemery et al. 2005, halved for a young tree): width and visible bole from the crown size.
constexpr double kAddedTrunkWidth = 0.06;   // of the crown width
constexpr double kAddedBoleHeight = 0.05;   // of the crown height, visible under the crown
constexpr double kAddedTrunkReach = 0.35;   // of the crown height: the trunk continues into the crown
// The crown is a rounded solid: its half depth is this times the in-plane distance to its edge.
constexpr double kCrownDepth = 0.8;
// Branches leave the front plane by at most this slope (dz / ds).
constexpr double kMaxDepthSlope = 0.5;
// Wood outside the crown stays within this part of the tree's width from the front plane.
constexpr double kWoodDepthCap = 0.25;
// Medial-axis nodes every this many radii along a chain (clamped to [kMinStepPx, kMaxStepPx]).
constexpr double kStepPerRadius = 0.75;
constexpr double kMinStepPx = 2.0, kMaxStepPx = 10.0;
// A skeleton pixel's radius: the distance to the nearest background pixel centre, less the
// average half pixel between that centre and the edge (even and odd widths).
constexpr double kEdgeOffsetPx = 0.25;
constexpr double kMinRadiusPx = 0.3;
// Sub-pixel centring of wood nodes (see there): probe step along the normal, the most a node
// moves, and how much wider than the inscribed diameter a cross-section may be.
constexpr double kCentreProbePx = 0.25;
constexpr double kCentreMaxShiftPx = 1.0;
constexpr double kCentreWidthSlackPx = 1.5;
constexpr double kCentreWidthMaxPx = 6.0;
// Pieces of the medial axis not connected to the root (drawn blobs beside the stem) smaller than
// this many pixels are dropped.
constexpr int kMinPiecePx = 4;
constexpr int kCropMargin = 2;
// A twig tip is at most this many leaf lengths thick (about 1 cm for a 10 m tree's 0.35 m leaves);
// twigs carrying others thicken by the pipe model.
constexpr double kTwigRadius = 0.03;
// Twigs reach at most this many leaf lengths beyond the medial disk of the crown limb they grow on.
constexpr double kMaxTwigLeaves = 2.5;
constexpr int kTwigChecks = 8;  // points along a twig tested against the silhouette
// Rim leaves: one every this many leaf lengths along the crown's outline, tilted out of the
// front plane by at most this angle (radians), so the outline stays covered from the front.
constexpr double kRimSpacing = 0.5;
constexpr double kRimTilt = 0.7;
constexpr double kInf = 1e20;

double median(std::vector<double> v) {
  if (v.empty()) return 0;
  const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

// 1D squared distance transform of f (Felzenszwalb and Huttenlocher 2012, lower envelope of parabolas).
void dt1d(const float* f, float* d, int n, std::vector<int>& v, std::vector<float>& z) {
  int k = 0;
  v[0] = 0;
  z[0] = -std::numeric_limits<float>::infinity();
  z[1] = std::numeric_limits<float>::infinity();
  for (int q = 1; q < n; ++q) {
    float s = 0;
    while (true) {
      const int p = v[static_cast<std::size_t>(k)];
      s = ((f[q] + static_cast<float>(q) * q) - (f[p] + static_cast<float>(p) * p)) / (2.0f * static_cast<float>(q - p));
      if (s <= z[static_cast<std::size_t>(k)] && k > 0) {
        --k;
      } else {
        break;
      }
    }
    if (s <= z[static_cast<std::size_t>(k)]) {  // k == 0 and the new parabola hides the first
      v[0] = q;
      z[1] = std::numeric_limits<float>::infinity();
      continue;
    }
    ++k;
    v[static_cast<std::size_t>(k)] = q;
    z[static_cast<std::size_t>(k)] = s;
    z[static_cast<std::size_t>(k) + 1] = std::numeric_limits<float>::infinity();
  }
  k = 0;
  for (int q = 0; q < n; ++q) {
    while (z[static_cast<std::size_t>(k) + 1] < static_cast<float>(q)) ++k;
    const int p = v[static_cast<std::size_t>(k)];
    d[q] = static_cast<float>(q - p) * static_cast<float>(q - p) + f[p];
  }
}

struct Grid {
  int w = 0, h = 0;
  std::size_t at(int x, int y) const { return static_cast<std::size_t>(y) * static_cast<std::size_t>(w) + static_cast<std::size_t>(x); }
};

// Leaf cards (4 vertices, 6 indices each, in order) with a point more than kCardSlackPx outside
// the silhouette in the front view are dropped: make_foliage's clip gives up after a few shrinks.
constexpr double kCardSlackPx = 0.5;
template <class Sd>
void drop_cards_outside(Mesh& m, const Sd& sd_px) {
  const std::size_t cards = m.positions.size() / 4;
  if (cards == 0 || m.indices.size() != 6 * cards) return;
  std::size_t w = 0;
  for (std::size_t c = 0; c < cards; ++c) {
    // Corners, edge midpoints and centre: a card bridging two drawn lines has its corners on
    // the lines and its middle over the gap.
    bool ok = true;
    const auto corner = [&](std::size_t k) { return m.positions[4 * c + (k % 4)].cast<double>(); };
    for (std::size_t k = 0; k < 4 && ok; ++k)
      ok = sd_px(corner(k)) <= kCardSlackPx && sd_px(0.5 * (corner(k) + corner(k + 1))) <= kCardSlackPx;
    ok = ok && sd_px(0.5 * (corner(0) + corner(2))) <= kCardSlackPx;
    if (!ok) continue;
    for (std::size_t k = 0; k < 4; ++k) {
      m.positions[4 * w + k] = m.positions[4 * c + k];
      if (!m.normals.empty()) m.normals[4 * w + k] = m.normals[4 * c + k];
      if (!m.uvs.empty()) m.uvs[4 * w + k] = m.uvs[4 * c + k];
      if (!m.colors.empty()) m.colors[4 * w + k] = m.colors[4 * c + k];
    }
    ++w;
  }
  m.positions.resize(4 * w);
  if (!m.normals.empty()) m.normals.resize(4 * w);
  if (!m.uvs.empty()) m.uvs.resize(4 * w);
  if (!m.colors.empty()) m.colors.resize(4 * w);
  m.indices.resize(6 * w);
  for (std::size_t c = 0; c < w; ++c) {
    const auto b = static_cast<std::uint32_t>(4 * c);
    const std::uint32_t q[6] = {b, b + 1, b + 2, b, b + 2, b + 3};
    std::copy(q, q + 6, m.indices.begin() + static_cast<std::ptrdiff_t>(6 * c));
  }
  for (auto& s : m.submeshes) s.index_count = static_cast<std::uint32_t>(m.indices.size());
}

constexpr int kDx[8] = {0, 1, 1, 1, 0, -1, -1, -1};  // N, NE, E, SE, S, SW, W, NW (Zhang-Suen P2..P9)
constexpr int kDy[8] = {-1, -1, 0, 1, 1, 1, 0, -1};

}  // namespace

std::vector<float> squared_distance_transform(const std::vector<std::uint8_t>& site, int width, int height) {
  const float big = 1e12f;
  std::vector<float> out(site.size());
  for (std::size_t i = 0; i < site.size(); ++i) out[i] = site[i] ? 0.0f : big;
  const int n = std::max(width, height);
  std::vector<float> f(static_cast<std::size_t>(n)), d(static_cast<std::size_t>(n));
  std::vector<int> v(static_cast<std::size_t>(n));
  std::vector<float> z(static_cast<std::size_t>(n) + 1);
  for (int x = 0; x < width; ++x) {
    for (int y = 0; y < height; ++y) f[static_cast<std::size_t>(y)] = out[static_cast<std::size_t>(y) * width + x];
    dt1d(f.data(), d.data(), height, v, z);
    for (int y = 0; y < height; ++y) out[static_cast<std::size_t>(y) * width + x] = d[static_cast<std::size_t>(y)];
  }
  for (int y = 0; y < height; ++y) {
    float* row = out.data() + static_cast<std::size_t>(y) * width;
    std::copy(row, row + width, f.begin());
    dt1d(f.data(), d.data(), width, v, z);
    std::copy(d.begin(), d.begin() + width, row);
  }
  return out;
}

void thin_zhang_suen(std::vector<std::uint8_t>& img, int w, int h) {
  // Zhang and Suen (1984), two sub-iterations, run on a list of contour candidates so the cost
  // follows the area eroded rather than (iterations x image size). The decisions of a
  // sub-iteration all read the image as it was before it, so the list's order does not matter.
  const Grid g{w, h};
  std::vector<std::uint8_t> listed(img.size(), 0);
  std::vector<std::size_t> cand;
  const auto is = [&](std::size_t i) { return img[i] != 0; };
  for (int y = 1; y < h - 1; ++y)
    for (int x = 1; x < w - 1; ++x) {
      const std::size_t i = g.at(x, y);
      if (!is(i)) continue;
      bool edge = false;
      for (int k = 0; k < 8 && !edge; ++k) edge = !is(g.at(x + kDx[k], y + kDy[k]));
      if (edge) {
        cand.push_back(i);
        listed[i] = 1;
      }
    }
  std::vector<std::size_t> del, next;
  int quiet = 0;
  for (int it = 0; quiet < 2; ++it) {
    const bool first = (it % 2) == 0;
    del.clear();
    for (std::size_t i : cand) {
      if (!is(i)) continue;
      const int x = static_cast<int>(i % static_cast<std::size_t>(w)), y = static_cast<int>(i / static_cast<std::size_t>(w));
      if (x < 1 || y < 1 || x >= w - 1 || y >= h - 1) continue;
      int p[8];
      int b = 0;
      for (int k = 0; k < 8; ++k) {
        p[k] = is(g.at(x + kDx[k], y + kDy[k])) ? 1 : 0;
        b += p[k];
      }
      if (b < 2 || b > 6) continue;
      int a = 0;
      for (int k = 0; k < 8; ++k) a += (p[k] == 0 && p[(k + 1) % 8] == 1) ? 1 : 0;
      if (a != 1) continue;
      // P2 = p[0], P4 = p[2], P6 = p[4], P8 = p[6].
      if (first ? (p[0] * p[2] * p[4] != 0 || p[2] * p[4] * p[6] != 0)
                : (p[0] * p[2] * p[6] != 0 || p[0] * p[4] * p[6] != 0))
        continue;
      del.push_back(i);
    }
    for (std::size_t i : del) img[i] = 0;
    quiet = del.empty() ? quiet + 1 : 0;
    next.clear();
    for (std::size_t i : cand) {
      listed[i] = 0;
      if (is(i)) next.push_back(i);
    }
    for (std::size_t i : next) listed[i] = 1;
    for (std::size_t i : del) {
      const int x = static_cast<int>(i % static_cast<std::size_t>(w)), y = static_cast<int>(i / static_cast<std::size_t>(w));
      for (int k = 0; k < 8; ++k) {
        const int nx = x + kDx[k], ny = y + kDy[k];
        if (nx < 0 || ny < 0 || nx >= w || ny >= h) continue;
        const std::size_t j = g.at(nx, ny);
        if (is(j) && !listed[j]) {
          listed[j] = 1;
          next.push_back(j);
        }
      }
    }
    std::swap(cand, next);
  }
}

SilhouetteTree grow_silhouette_tree(const SilhouetteRaster& mask, const SilhouetteFrame& frame,
                                    const GrowthParameters& params, const FoliageOptions& foliage,
                                    const SilhouetteTreeOptions& options, const std::string& source) {
  if (!mask.pixels || mask.width <= 0 || mask.height <= 0 ||
      mask.pixels->size() != static_cast<std::size_t>(mask.width) * static_cast<std::size_t>(mask.height))
    throw InputError(source, "the silhouette is empty");
  if (!(frame.scale_m_per_px > 0)) throw InputError(source, "the silhouette has no scale");
  const auto& px = *mask.pixels;
  int bx0 = mask.width, bx1 = -1, by0 = mask.height, by1 = -1;
  for (int y = 0; y < mask.height; ++y)
    for (int x = 0; x < mask.width; ++x)
      if (px[static_cast<std::size_t>(y) * mask.width + x]) {
        bx0 = std::min(bx0, x), bx1 = std::max(bx1, x), by0 = std::min(by0, y), by1 = std::max(by1, y);
      }
  if (by1 < 0) throw InputError(source, "the silhouette is empty");
  const int hs = by1 - by0 + 1;
  if (hs < 8) throw InputError(source, "the silhouette is only " + std::to_string(hs) + " rows high");

  SilhouetteTree out;
  const double scale = frame.scale_m_per_px;
  // Work on the silhouette's bounding box with a background margin.
  const int ox = bx0 - kCropMargin, oy = by0 - kCropMargin;
  const Grid g{bx1 - bx0 + 1 + 2 * kCropMargin, by1 - by0 + 1 + 2 * kCropMargin};
  const std::size_t n = static_cast<std::size_t>(g.w) * static_cast<std::size_t>(g.h);
  std::vector<std::uint8_t> fg(n, 0), bg(n, 1);
  for (int y = by0; y <= by1; ++y)
    for (int x = bx0; x <= bx1; ++x)
      if (px[static_cast<std::size_t>(y) * mask.width + x]) {
        fg[g.at(x - ox, y - oy)] = 1;
        bg[g.at(x - ox, y - oy)] = 0;
      }
  std::vector<float> din = squared_distance_transform(bg, g.w, g.h);   // inside: to the background
  std::vector<float> dout = squared_distance_transform(fg, g.w, g.h);  // outside: to the tree
  for (auto& d : din) d = std::sqrt(d);
  for (auto& d : dout) d = std::sqrt(d);
  const int bottom = by1 - oy;  // crop row of the lowest silhouette row
  const double hpx = hs;
  // Metres from continuous crop coordinates (pixel edges at integers, centres at +0.5).
  const auto to_x = [&](double cx) { return (cx + ox - frame.axis_px) * scale; };
  const auto to_y = [&](double cy) { return (frame.root_row_px - (cy + oy)) * scale; };
  const auto din_at = [&](int x, int y) { return static_cast<double>(din[g.at(x, y)]); };

  // Crown only: no part of the lowest quarter is a trunk, i.e. no section from the bottom up is
  // kCrownOnlyAspect times as tall as it is wide (a round crown's bottom reaches at most 0.29).
  bool crown_only = true;
  {
    int lo = g.w, hi = -1;
    for (int h = 1; h <= static_cast<int>(kCrownOnlyBand * hpx) && crown_only; ++h) {
      const int y = bottom - h + 1;
      for (int x = 0; x < g.w; ++x)
        if (fg[g.at(x, y)]) lo = std::min(lo, x), hi = std::max(hi, x);
      if (hi >= lo && h >= kCrownOnlyAspect * (hi - lo + 1)) crown_only = false;
    }
  }

  // Medial axis.
  std::vector<std::uint8_t> skel = fg;
  thin_zhang_suen(skel, g.w, g.h);

  // Root: the centre of the widest run of the lowest row (the trunk's foot).
  double root_cx = 0;
  {
    int best = -1, run_start = -1;
    for (int x = 0; x <= g.w; ++x) {
      const bool on = x < g.w && fg[g.at(x, bottom)];
      if (on && run_start < 0) run_start = x;
      if (!on && run_start >= 0) {
        if (x - run_start > best) best = x - run_start, root_cx = 0.5 * (run_start + x);
        run_start = -1;
      }
    }
  }
  // Crown only: the root is under the crown's area centroid.
  double crown_w_px = 0, crown_h_px = hpx;
  if (crown_only) {
    double sx = 0, cnt = 0;
    int x_lo = g.w, x_hi = 0;
    for (int y = 0; y < g.h; ++y)
      for (int x = 0; x < g.w; ++x)
        if (fg[g.at(x, y)]) sx += x, cnt += 1, x_lo = std::min(x_lo, x), x_hi = std::max(x_hi, x);
    root_cx = sx / std::max(1.0, cnt) + 0.5;
    crown_w_px = x_hi - x_lo + 1;
  }

  // The skeleton pixel nearest the foot (crown only: nearest the crown's centre at a third of
  // its height, where the added trunk ends) starts the trace.
  const double start_y = bottom + 0.5 - (crown_only ? kAddedTrunkReach * crown_h_px : 0.0);
  std::size_t start = n;
  {
    double best = kInf;
    for (int y = 0; y < g.h; ++y)
      for (int x = 0; x < g.w; ++x)
        if (skel[g.at(x, y)]) {
          const double d = std::hypot(x + 0.5 - root_cx, y + 0.5 - start_y);
          if (d < best) best = d, start = g.at(x, y);
        }
  }
  if (start != n && !crown_only) {
    // The root sits under the medial axis's foot, within the lowest row's run, so the trunk
    // rises straight from it.
    const double sx = static_cast<double>(start % g.w) + 0.5;
    double lo = root_cx, hi = root_cx;
    for (int x = static_cast<int>(root_cx); x >= 0 && fg[g.at(x, bottom)]; --x) lo = x + 0.5;
    for (int x = static_cast<int>(root_cx); x < g.w && fg[g.at(x, bottom)]; ++x) hi = x + 0.5;
    root_cx = std::clamp(sx, lo, hi);
  }
  if (start == n) {
    // No medial axis at all (a silhouette thinner than a pixel): use the foot itself.
    start = g.at(std::clamp(static_cast<int>(root_cx), 0, g.w - 1), bottom);
    skel[start] = 1;
  }

  // Trace: breadth first from the start over 8-connected skeleton pixels; pieces not connected
  // (blobs drawn apart from the stem) are joined to the nearest traced pixel, largest first.
  std::vector<int> parent(n, -2);  // -2: not traced; -1: the start
  std::vector<std::size_t> order;
  const auto bfs = [&](std::size_t s, int par) {
    std::size_t head = order.size();
    parent[s] = par;
    order.push_back(s);
    // Orthogonal neighbours first; a diagonal one that shares a skeleton 4-neighbour with this
    // pixel is reached through it, so the thinning's staircases give chains, not junctions.
    const auto on = [&](int x, int y) { return x >= 0 && y >= 0 && x < g.w && y < g.h && skel[g.at(x, y)] != 0; };
    while (head < order.size()) {
      const std::size_t i = order[head++];
      const int x = static_cast<int>(i % static_cast<std::size_t>(g.w)), y = static_cast<int>(i / static_cast<std::size_t>(g.w));
      for (int k : {0, 2, 4, 6, 1, 3, 5, 7}) {
        const int nx = x + kDx[k], ny = y + kDy[k];
        if (!on(nx, ny)) continue;
        if ((k % 2) == 1 && (on(nx, y) || on(x, ny))) continue;
        const std::size_t j = g.at(nx, ny);
        if (parent[j] == -2) {
          parent[j] = static_cast<int>(i);
          order.push_back(j);
        }
      }
    }
  };
  bfs(start, -1);
  {
    // Label the untraced pieces.
    std::vector<int> label(n, -1);
    std::vector<std::vector<std::size_t>> pieces;
    for (std::size_t i = 0; i < n; ++i) {
      if (!skel[i] || parent[i] != -2 || label[i] >= 0) continue;
      std::vector<std::size_t> piece{i};
      label[i] = static_cast<int>(pieces.size());
      for (std::size_t h = 0; h < piece.size(); ++h) {
        const int x = static_cast<int>(piece[h] % static_cast<std::size_t>(g.w)), y = static_cast<int>(piece[h] / static_cast<std::size_t>(g.w));
        for (int k = 0; k < 8; ++k) {
          const int nx = x + kDx[k], ny = y + kDy[k];
          if (nx < 0 || ny < 0 || nx >= g.w || ny >= g.h) continue;
          const std::size_t j = g.at(nx, ny);
          if (skel[j] && label[j] < 0) label[j] = label[i], piece.push_back(j);
        }
      }
      if (static_cast<int>(piece.size()) >= kMinPiecePx) pieces.push_back(std::move(piece));
      else for (std::size_t j : piece) skel[j] = 0;
    }
    std::vector<std::size_t> idx(pieces.size());
    std::iota(idx.begin(), idx.end(), 0);
    std::stable_sort(idx.begin(), idx.end(), [&](std::size_t a, std::size_t b) { return pieces[a].size() > pieces[b].size(); });
    for (std::size_t pi : idx) {
      double best = kInf;
      std::size_t from = n, to = n;
      for (std::size_t j : pieces[pi]) {
        const int x = static_cast<int>(j % static_cast<std::size_t>(g.w)), y = static_cast<int>(j / static_cast<std::size_t>(g.w));
        for (std::size_t i : order) {
          const int ix = static_cast<int>(i % static_cast<std::size_t>(g.w)), iy = static_cast<int>(i / static_cast<std::size_t>(g.w));
          const double d = static_cast<double>((ix - x) * (ix - x) + (iy - y) * (iy - y));
          if (d < best) best = d, from = i, to = j;
        }
      }
      if (to < n && parent[to] == -2) bfs(to, static_cast<int>(from));
    }
  }

  // Children counts and spur pruning (a spur: a chain from a tip to a junction shorter than the
  // junction's radius; Blum's medial axis branches into every boundary bump).
  std::vector<int> nchild(n, 0);
  for (std::size_t i : order)
    if (parent[i] >= 0) ++nchild[static_cast<std::size_t>(parent[i])];
  std::vector<std::uint8_t> alive(n, 0);
  for (std::size_t i : order) alive[i] = 1;
  for (int pass = 0; pass < 2; ++pass) {
    // Spurs are found on the graph as it is at the start of the pass and removed together, so
    // removing one never turns the rest of a long branch into a spur within the pass.
    std::vector<std::pair<std::vector<std::size_t>, std::size_t>> spurs;
    for (auto it = order.rbegin(); it != order.rend(); ++it) {
      const std::size_t tip = *it;
      if (!alive[tip] || nchild[tip] != 0) continue;
      std::vector<std::size_t> chain{tip};
      std::size_t cur = tip;
      double len = 0;
      while (parent[cur] >= 0 && nchild[static_cast<std::size_t>(parent[cur])] == 1) {
        const std::size_t p = static_cast<std::size_t>(parent[cur]);
        len += std::hypot(static_cast<double>(static_cast<int>(p % g.w) - static_cast<int>(cur % g.w)),
                          static_cast<double>(static_cast<int>(p / g.w) - static_cast<int>(cur / g.w)));
        cur = p;
        chain.push_back(cur);
      }
      if (parent[cur] < 0) continue;  // the chain reaches the start: the stem itself
      const std::size_t junction = static_cast<std::size_t>(parent[cur]);
      const int jx = static_cast<int>(junction % g.w), jy = static_cast<int>(junction / g.w);
      // Prongs of the medial axis into the corners of the trunk's foot point down near the
      // ground: also spurs.
      const int ty = static_cast<int>(tip / g.w);
      const bool foot_prong = ty > jy && bottom - ty < kTrunkBandHi * hpx;
      if (foot_prong || len + 1.0 < kSpurRatio * din_at(jx, jy) + kSpurMinPx) spurs.emplace_back(std::move(chain), junction);
    }
    // A junction keeps at least one child: its longest branch is not a spur of itself.
    for (auto& [chain, junction] : spurs) {
      if (nchild[junction] <= 1) continue;
      for (std::size_t c : chain) alive[c] = 0;
      --nchild[junction];
    }
  }

  // Trunk measurements along the main axis from the start (the child holding the most pixels).
  std::vector<int> sub(n, 0);
  for (auto it = order.rbegin(); it != order.rend(); ++it)
    if (alive[*it]) {
      sub[*it] += 1;
      if (parent[*it] >= 0) sub[static_cast<std::size_t>(parent[*it])] += sub[*it];
    }
  std::vector<std::vector<std::size_t>> kids(0);
  std::vector<int> first_kid(n, -1), next_sib(n, -1);
  for (auto it = order.rbegin(); it != order.rend(); ++it) {
    const std::size_t i = *it;
    if (!alive[i] || parent[i] < 0) continue;
    const std::size_t p = static_cast<std::size_t>(parent[i]);
    next_sib[i] = first_kid[p];
    first_kid[p] = static_cast<int>(i);
  }
  double trunk_r_px = 0;
  std::vector<std::size_t> trunk_band_px;  // the main axis's pixels in the trunk band
  {
    std::vector<double> band;
    std::size_t cur = start;
    const double y0 = bottom + 0.5;
    double lean_dx = 0, lean_dy = 0;
    const int sx = static_cast<int>(start % g.w);
    while (true) {
      const int x = static_cast<int>(cur % g.w), y = static_cast<int>(cur / g.w);
      const double h = y0 - (y + 0.5);
      if (h >= kTrunkBandLo * hpx && h <= kTrunkBandHi * hpx) {
        band.push_back(din_at(x, y) - kEdgeOffsetPx);
        trunk_band_px.push_back(cur);
      }
      if (h <= kLeanBand * hpx) lean_dx = x - sx, lean_dy = h;
      if (h > std::max(kTrunkBandHi, kLeanBand) * hpx) break;
      int best = -1;
      for (int c = first_kid[cur]; c >= 0; c = next_sib[static_cast<std::size_t>(c)])
        if (best < 0 || sub[static_cast<std::size_t>(c)] > sub[static_cast<std::size_t>(best)]) best = c;
      if (best < 0) break;
      cur = static_cast<std::size_t>(best);
    }
    trunk_r_px = band.empty() ? din_at(static_cast<int>(start % g.w), static_cast<int>(start / g.w)) - kEdgeOffsetPx : median(band);
    out.wood.trunk_lean = lean_dy > 0 ? lean_dx / lean_dy : 0.0;
  }
  if (crown_only) {
    trunk_r_px = 0.5 * kAddedTrunkWidth * crown_w_px;
    out.wood.crown_only = true;
    out.warnings.push_back("the mask shows no trunk (a crown only): added a trunk under the crown's centre, " +
                           std::to_string(static_cast<int>(std::lround(2 * trunk_r_px))) + " px wide and " +
                           std::to_string(static_cast<int>(std::lround(kAddedBoleHeight * crown_h_px))) +
                           " px below the crown (allometry from the crown's size)");
  }
  trunk_r_px = std::max(trunk_r_px, kMinRadiusPx);
  out.wood.trunk_width_px = 2 * trunk_r_px;
  out.wood.root_px = root_cx + ox;

  // Crown entry: wood tapers from the root outwards (the pipe model), so where the medial radius
  // grows to kBlobTrunkRatio times the thinnest wood met on the way up, the path has entered a
  // foliage mass; all beyond is crown.
  std::vector<std::uint8_t> crown_px(n, 0);
  {
    // A path through a foliage mass that narrows back to the wood it came from (a frond or a
    // limb leaving a junction's wide disk) is wood again.
    std::vector<float> run_min(n, 0.0f);
    for (std::size_t i : order) {
      if (!alive[i]) continue;
      const int x = static_cast<int>(i % g.w), y = static_cast<int>(i / g.w);
      const double h = bottom + 0.5 - (y + 0.5);
      const double d = din_at(x, y) - kEdgeOffsetPx;
      const bool has_parent = parent[i] >= 0 && alive[static_cast<std::size_t>(parent[i])];
      const std::size_t pi = has_parent ? static_cast<std::size_t>(parent[i]) : i;
      double m = has_parent ? run_min[pi] : trunk_r_px;
      if (crown_only && !has_parent) {
        crown_px[i] = 1;
      } else if (has_parent && crown_px[pi]) {
        crown_px[i] = d > m ? 1 : 0;  // m: the wood radius where the crown was entered
      } else if (d > kBlobTrunkRatio * m && d >= kMinBlobRadiusPx) {
        crown_px[i] = 1;
      }
      if (!crown_px[i] && h > kTrunkBandHi * hpx) m = std::min(m, d);
      run_min[i] = static_cast<float>(std::max(kMinRadiusPx, m));
    }
  }
  // The crown region: silhouette pixels the wood's tubes (medial disks) do not cover.
  std::vector<std::uint8_t> blob(fg);
  for (std::size_t i : order) {
    if (!alive[i] || crown_px[i]) continue;
    const int x = static_cast<int>(i % g.w), y = static_cast<int>(i / g.w);
    const int r = static_cast<int>(std::ceil(din_at(x, y))) + 1;
    const double r2 = static_cast<double>(r) * r;
    for (int yy = std::max(0, y - r); yy <= std::min(g.h - 1, y + r); ++yy)
      for (int xx = std::max(0, x - r); xx <= std::min(g.w - 1, x + r); ++xx)
        if ((xx - x) * (xx - x) + (yy - y) * (yy - y) <= r2) blob[g.at(xx, yy)] = 0;
  }
  for (std::size_t i = 0; i < n; ++i) {
    out.wood.crown_pixels += blob[i];
    out.wood.wood_pixels += fg[i] && !blob[i] ? 1 : 0;
  }

  // Silhouette solid for clipping: signed in-plane distance (px, < 0 inside) and depth.
  const auto sd_px = [&](double cx, double cy) {
    // Bilinear in the crop (pixel centres at +0.5); outside the crop, the distance to it.
    const double u = cx - 0.5, v = cy - 0.5;
    const double uc = std::clamp(u, 0.0, g.w - 1.0), vc = std::clamp(v, 0.0, g.h - 1.0);
    const int x0 = std::min(static_cast<int>(uc), g.w - 2), y0 = std::min(static_cast<int>(vc), g.h - 2);
    const double fx = uc - x0, fy = vc - y0;
    const auto s = [&](int x, int y) {
      const std::size_t i = g.at(x, y);
      return fg[i] ? -(static_cast<double>(din[i]) - 0.5) : static_cast<double>(dout[i]) - 0.5;
    };
    const double val = (1 - fy) * ((1 - fx) * s(x0, y0) + fx * s(x0 + 1, y0)) + fy * ((1 - fx) * s(x0, y0 + 1) + fx * s(x0 + 1, y0 + 1));
    return val + std::hypot(u - uc, v - vc);
  };
  const auto crop_x = [&](double xm) { return xm / scale + frame.axis_px - ox; };
  const auto crop_y = [&](double ym) { return frame.root_row_px - ym / scale - oy; };
  const double lip = std::sqrt(1.0 + kCrownDepth * kCrownDepth);
  // Leaf length (summer), also the depth every point of the crown's rim gets, so rim leaves
  // keep their size and the silhouette's edge is covered.
  const SeasonLook summer = season_look(Season::Summer);
  const double leaf_len = foliage.leaf_size * (foliage.tree_height / 10.0) * summer.size * std::max(0.05, foliage.size_scale);
  const auto solid = [&, lip, leaf_len](const Eigen::Vector3d& q) {
    const double s = sd_px(crop_x(q.x()), crop_y(q.y()));
    return std::max(s * scale, std::abs(q.z()) + kCrownDepth * std::min(0.0, s) * scale - leaf_len) / lip;
  };

  // Skeleton nodes along the traced, pruned pixel tree.
  Rng rng(options.seed);
  Skeleton& sk = out.skeleton;
  sk.set_up(UpAxis::Y);
  std::vector<std::uint8_t> is_crown;  // per skeleton node
  std::vector<double> din_node;       // per skeleton node, px
  const double wood_zcap = kWoodDepthCap * (bx1 - bx0 + 1) * scale;
  const auto zcap_at = [&](double cx, double cy, bool crown) {
    return crown ? kCrownDepth * std::max(0.0, -sd_px(cx, cy)) * scale : wood_zcap;
  };
  const int root_node = sk.add_node(Eigen::Vector3d(to_x(root_cx), crown_only ? -kAddedBoleHeight * crown_h_px * scale : 0.0, 0.0),
                                    trunk_r_px * scale, -1);
  is_crown.push_back(0);
  din_node.push_back(trunk_r_px);
  int trace_anchor = root_node;
  if (!crown_only) {
    // The trunk leaves the ground upright for one radius, so its foot ring is level (no
    // geometry below the root).
    trace_anchor = sk.add_node(sk.node(root_node).position + Eigen::Vector3d(0, trunk_r_px * scale, 0), trunk_r_px * scale, root_node);
    is_crown.push_back(0);
    din_node.push_back(trunk_r_px);
  }
  if (crown_only) {
    // The added trunk runs straight up into the crown to the start of its medial axis.
    // It ends a third of the way into the crown under its centre (a blob's medial axis can be a
    // single pixel anywhere); that end is crown, so twigs can grow from it.
    const Eigen::Vector3d a = sk.node(root_node).position, b(to_x(root_cx), to_y(start_y), 0.0);
    const int steps = std::max(2, static_cast<int>(std::ceil((b - a).norm() / (kMaxStepPx * scale))));
    for (int k = 1; k <= steps; ++k) {
      trace_anchor = sk.add_node(a + (b - a) * (static_cast<double>(k) / steps), trunk_r_px * scale, trace_anchor);
      is_crown.push_back(k == steps ? 1 : 0);
      din_node.push_back(k == steps ? std::max(trunk_r_px, -sd_px(root_cx, start_y)) : trunk_r_px);
    }
  }
  // Walk the pixel tree depth first, emitting a node every step along chains, and at junctions
  // and tips. Each chain draws its own depth slope; the one through the start is in the front plane.
  std::vector<int> node_of(n, -1);
  struct Item {
    std::size_t pixel;
    int node;      // skeleton node of the chain so far
    double acc;    // pixel path length since that node
    double slope;  // dz / ds of this chain
  };
  std::vector<Item> stack;
  stack.push_back({start, trace_anchor, 1e9, 0.0});
  while (!stack.empty()) {
    Item it = stack.back();
    stack.pop_back();
    const std::size_t i = it.pixel;
    const int x = static_cast<int>(i % g.w), y = static_cast<int>(i / g.w);
    const Eigen::Vector3d& pp = sk.node(it.node).position;
    const double cxp = x + 0.5, cyp = y + 0.5;
    const double step = std::clamp(kStepPerRadius * din_at(x, y), kMinStepPx, kMaxStepPx);
    const int kids_n = nchild[i];
    int here = it.node;
    const bool crown = crown_px[i] != 0;
    const Eigen::Vector3d pos_xy(to_x(cxp), to_y(cyp), 0.0);
    const double ds = (pos_xy - Eigen::Vector3d(pp.x(), pp.y(), 0.0)).norm();
    if (it.acc >= step || kids_n != 1 || it.node == trace_anchor) {
      const double zc = zcap_at(cxp, cyp, crown);
      const double z = std::clamp(pp.z() + it.slope * ds, -zc, zc);
      here = sk.add_node(Eigen::Vector3d(pos_xy.x(), pos_xy.y(), z), 0.0, it.node);
      is_crown.push_back(crown ? 1 : 0);
      din_node.push_back(din_at(x, y));
      it.acc = 0;
    }
    node_of[i] = here;
    bool first = true;
    for (int c = first_kid[i]; c >= 0; c = next_sib[static_cast<std::size_t>(c)]) {
      const std::size_t ci = static_cast<std::size_t>(c);
      if (!alive[ci]) continue;
      const int cx = static_cast<int>(ci % g.w), cy = static_cast<int>(ci / g.w);
      const double d = std::hypot(static_cast<double>(cx - x), static_cast<double>(cy - y));
      // At a junction every child but the first starts a chain with its own slope.
      const double slope = (kids_n > 1 && !first) ? rng.uniform(-kMaxDepthSlope, kMaxDepthSlope) : it.slope;
      stack.push_back({ci, here, here == it.node ? it.acc + d : d, slope});
      first = false;
    }
  }

  // Sub-pixel centring of the wood: the medial axis of a line an even number of pixels wide runs
  // on one of its two middle pixels (half a pixel off), and din - kEdgeOffsetPx is the half width
  // only on average. Each wood chain node moves to the middle of the silhouette's cross-section
  // perpendicular to its chain and takes half that width as its medial radius.
  {
    std::vector<Eigen::Vector3d> pos(sk.size());
    std::vector<std::uint8_t> centred(sk.size(), 0);
    for (std::size_t id = 0; id < sk.size(); ++id) pos[id] = sk.node(static_cast<int>(id)).position;
    for (std::size_t id = 0; id < sk.size(); ++id) {
      const auto& nd = sk.node(static_cast<int>(id));
      const int self = static_cast<int>(id);
      if (nd.parent < 0 || self == trace_anchor || nd.parent == root_node || is_crown[id] || nd.children.size() != 1) continue;
      const Eigen::Vector3d t3 = pos[static_cast<std::size_t>(nd.children.front())] - pos[static_cast<std::size_t>(nd.parent)];
      Eigen::Vector2d t(t3.x(), t3.y());
      if (t.norm() < 1e-12) continue;
      t.normalize();
      const Eigen::Vector2d nrm(-t.y(), t.x());  // metres, y up
      const double cx = crop_x(pos[id].x()), cy = crop_y(pos[id].y());
      if (sd_px(cx, cy) >= 0) continue;
      const double reach = din_node[id] + kCentreWidthSlackPx + 1.0;
      // Distance (px) along +/- the normal to the silhouette's edge (sd_px = 0), or -1.
      const auto edge = [&](double sign) {
        const double ux = sign * nrm.x(), uy = -sign * nrm.y();  // crop y runs down
        double lo = 0;
        for (double s = kCentreProbePx; s <= reach; s += kCentreProbePx) {
          if (sd_px(cx + s * ux, cy + s * uy) >= 0) {
            double hi = s;
            for (int k = 0; k < 8; ++k) {
              const double mid = 0.5 * (lo + hi);
              (sd_px(cx + mid * ux, cy + mid * uy) >= 0 ? hi : lo) = mid;
            }
            return 0.5 * (lo + hi);
          }
          lo = s;
        }
        return -1.0;
      };
      const double sp = edge(1.0), sm = edge(-1.0);
      if (sp < 0 || sm < 0) continue;
      const double width = sp + sm, shift = 0.5 * (sp - sm);
      // A cross-section much wider than the inscribed disk crosses a junction or a blob.
      if (width > 2.0 * din_node[id] + kCentreWidthSlackPx || std::abs(shift) > kCentreMaxShiftPx) continue;
      sk.node(self).position += Eigen::Vector3d(nrm.x(), nrm.y(), 0.0) * (shift * scale);
      // Thin lines take the measured width (din is off by up to half a pixel there); thicker wood
      // keeps the inscribed radius, which is steadier along the limb.
      if (width <= kCentreWidthMaxPx) {
        din_node[id] = 0.5 * width + kEdgeOffsetPx;
        centred[id] = 1;
      }
    }
    // Junctions and tips have no cross-section: on a centred thin line they keep the width
    // measured just below them, so the limbs above are not capped at the coarser inscribed
    // radius (a node is never thicker than its parent; parents precede children).
    for (std::size_t id = 0; id < sk.size(); ++id) {
      const auto& nd = sk.node(static_cast<int>(id));
      if (nd.parent < 0 || centred[id] || is_crown[id] || nd.children.size() == 1) continue;
      const std::size_t pu = static_cast<std::size_t>(nd.parent);
      if (!centred[pu]) continue;
      din_node[id] = std::max(din_node[id], din_node[pu]);
      centred[id] = 1;
    }
    // A thin trunk takes its width from the same cross-sections (the nodes on the trunk band).
    std::vector<double> band;
    for (std::size_t i : trunk_band_px) {
      const int id = node_of[i];
      if (id >= 0 && centred[static_cast<std::size_t>(id)])
        band.push_back(din_node[static_cast<std::size_t>(id)] - kEdgeOffsetPx);
    }
    if (!crown_only && !band.empty()) {
      trunk_r_px = std::max(kMinRadiusPx, median(band));
      out.wood.trunk_width_px = 2 * trunk_r_px;
    }
  }

  // Stems: forks in the lowest kStemForkHeight whose branches rise as wood.
  {
    int stems = 1;
    for (std::size_t id = 0; id < sk.size(); ++id) {
      const auto& nd = sk.node(static_cast<int>(id));
      if (nd.children.size() < 2 || is_crown[id] || nd.position.y() > kStemForkHeight * hpx * scale) continue;
      int wood_kids = 0;
      for (int c : nd.children) {
        // A stem keeps going: the chain must rise a tenth of the height as wood.
        int cur = c;
        double rise = 0;
        while (cur >= 0 && !is_crown[static_cast<std::size_t>(cur)] && rise < 0.1 * hpx * scale) {
          rise = sk.node(cur).position.y() - nd.position.y();
          cur = sk.node(cur).children.empty() ? -1 : sk.node(cur).children.front();
        }
        if (rise >= 0.1 * hpx * scale || (cur >= 0 && is_crown[static_cast<std::size_t>(cur)])) ++wood_kids;
      }
      stems += std::max(0, wood_kids - 1);
    }
    out.wood.stems = stems;
  }

  // Twigs: seeded points over the crown part, each joined to the nearest crown node.
  const double spacing_px = std::max(2.0, options.twig_spacing * leaf_len / scale);
  std::vector<int> crown_nodes;
  for (std::size_t id = 0; id < sk.size(); ++id)
    if (is_crown[id]) crown_nodes.push_back(static_cast<int>(id));
  if (crown_nodes.empty())
    for (std::size_t id = 0; id < sk.size(); ++id) crown_nodes.push_back(static_cast<int>(id));
  const std::size_t wood_nodes = sk.size();
  std::vector<std::uint8_t> is_twig(sk.size(), 0);
  std::size_t limb_count = crown_nodes.size();
  const auto add_twig = [&](const Eigen::Vector3d& target) {
    int best = -1;
    double bd = kInf;
    // From the nearest limb; from an earlier twig only where no limb reaches (a blob whose medial
    // axis is a point).
    for (int pass = 0; pass < 2 && best < 0; ++pass) {
      const std::size_t b = pass == 0 ? 0 : limb_count, e = pass == 0 ? limb_count : crown_nodes.size();
      for (std::size_t k = b; k < e; ++k) {
        const int id = crown_nodes[k];
        const Eigen::Vector3d off = target - sk.node(id).position;
        const double reach = std::max(0.0, din_node[static_cast<std::size_t>(id)]) * scale + kMaxTwigLeaves * leaf_len;
        if (off.x() * off.x() + off.y() * off.y() > reach * reach) continue;  // in the front plane
        const double d = off.squaredNorm();
        if (d < bd) bd = d, best = id;
      }
    }
    // Too far from any crown limb: an uncovered end of a line or spur, not foliage.
    if (best < 0 || bd < 1e-12) return -1;
    const Eigen::Vector3d off = target - sk.node(best).position;
    // A twig runs inside the silhouette (seen from the front).
    for (int k = 1; k < kTwigChecks; ++k) {
      const Eigen::Vector3d q = sk.node(best).position + off * (static_cast<double>(k) / kTwigChecks);
      if (sd_px(crop_x(q.x()), crop_y(q.y())) > kCardSlackPx) return -1;
    }
    const Eigen::Vector3d a = sk.node(best).position;
    const double len = std::sqrt(bd);
    const int segs = std::clamp(static_cast<int>(std::ceil(len / leaf_len)), 1, 4);
    int prev = best;
    for (int k = 1; k <= segs; ++k) {
      prev = sk.add_node(a + (target - a) * (static_cast<double>(k) / segs), 0.0, prev);
      is_crown.push_back(1);
      is_twig.push_back(1);
      din_node.push_back(0);
      crown_nodes.push_back(prev);  // later twigs may grow from this one (space colonisation)
    }
    ++out.twigs;
    return prev;
  };
  // Targets nearest the crown limbs first, so farther ones grow from the twigs before them.
  const std::size_t limb_nodes = limb_count;
  const auto limb_distance = [&](const Eigen::Vector3d& t) {
    double best = kInf;
    for (std::size_t k = 0; k < limb_nodes; ++k) {
      const Eigen::Vector3d d = sk.node(crown_nodes[k]).position - t;
      best = std::min(best, d.x() * d.x() + d.y() * d.y());
    }
    return best;
  };
  const auto by_limb_distance = [&](std::vector<std::pair<double, std::size_t>>& keys) {
    std::stable_sort(keys.begin(), keys.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  };
  // Rim leaves: the crown's outline is where the silhouette is judged, so twigs also reach
  // points just inside it every kRimSpacing leaf lengths, and each carries a card laid along the
  // outline (set after the foliage below).
  struct RimLeaf {
    int node;
    Eigen::Vector3d tangent, inward;
  };
  std::vector<RimLeaf> rim;
  const double card_w = leaf_len / std::max(1.0, foliage.leaf_aspect);
  if (out.wood.crown_pixels > 0) {
    const int gx = static_cast<int>(std::ceil(g.w / spacing_px)), gy = static_cast<int>(std::ceil(g.h / spacing_px));
    std::vector<Eigen::Vector3d> targets;
    for (int j = 0; j < gy; ++j)
      for (int i = 0; i < gx; ++i) {
        const double cx = (i + rng.uniform()) * spacing_px, cy = (j + rng.uniform()) * spacing_px;
        const double u = rng.uniform(-1.0, 1.0);
        const int ix = static_cast<int>(cx), iy = static_cast<int>(cy);
        if (ix >= g.w || iy >= g.h || !blob[g.at(ix, iy)]) continue;
        targets.emplace_back(to_x(cx), to_y(cy), u * zcap_at(cx, cy, true));
      }
    std::vector<std::pair<double, std::size_t>> keys;
    for (std::size_t k = 0; k < targets.size(); ++k) keys.emplace_back(limb_distance(targets[k]), k);
    by_limb_distance(keys);
    for (const auto& [key, k] : keys) add_twig(targets[k]);
    // Outline pixels of the crown region, one per cell of the rim spacing.
    const double rim_px = std::max(2.0, kRimSpacing * leaf_len / scale);
    const int rx = static_cast<int>(std::ceil(g.w / rim_px)), ry = static_cast<int>(std::ceil(g.h / rim_px));
    std::vector<std::uint8_t> cell_used(static_cast<std::size_t>(rx) * static_cast<std::size_t>(ry), 0);
    const double inset_px = 0.5 * card_w / scale;
    std::vector<Eigen::Vector3d> rim_targets, rim_inward;
    for (int y = 1; y < g.h - 1; ++y)
      for (int x = 1; x < g.w - 1; ++x) {
        if (!blob[g.at(x, y)]) continue;
        if (fg[g.at(x - 1, y)] && fg[g.at(x + 1, y)] && fg[g.at(x, y - 1)] && fg[g.at(x, y + 1)]) continue;
        const std::size_t c = static_cast<std::size_t>(static_cast<int>(y / rim_px)) * static_cast<std::size_t>(rx) +
                              static_cast<std::size_t>(static_cast<int>(x / rim_px));
        if (cell_used[c]) continue;
        cell_used[c] = 1;
        // Inward normal: the gradient of the signed distance (px), central differences.
        const double cx = x + 0.5, cy = y + 0.5;
        Eigen::Vector2d gsd(sd_px(cx + 1, cy) - sd_px(cx - 1, cy), sd_px(cx, cy + 1) - sd_px(cx, cy - 1));
        if (gsd.norm() < 1e-9) continue;
        gsd.normalize();
        const double bx = cx - gsd.x() * inset_px, by = cy - gsd.y() * inset_px;
        const double z = rng.uniform(-0.5, 0.5) * leaf_len;
        rim_targets.emplace_back(to_x(bx), to_y(by), z);
        rim_inward.emplace_back(-gsd.x(), gsd.y(), 0.0);  // image y runs down, metres y up
      }
    keys.clear();
    for (std::size_t k = 0; k < rim_targets.size(); ++k) keys.emplace_back(limb_distance(rim_targets[k]), k);
    by_limb_distance(keys);
    for (const auto& [key, k] : keys) {
      const int tip = add_twig(rim_targets[k]);
      if (tip < 0) continue;
      const Eigen::Vector3d& inward = rim_inward[k];
      rim.push_back({tip, Eigen::Vector3d(-inward.y(), inward.x(), 0.0), inward});
    }
  }
  is_twig.resize(sk.size(), 0);
  static_cast<void>(wood_nodes);

  // Radii: wood from the distance transform (never thicker than its parent, the root the
  // trunk's), crown by the pipe model from the wood node it grows from (Shinozaki et al. 1964).
  {
    const std::vector<int> pre = sk.preorder();
    std::vector<double> q(sk.size(), 0.0);
    for (auto it = pre.rbegin(); it != pre.rend(); ++it) {
      const auto& nd = sk.node(*it);
      double a = 0;
      for (int c : nd.children) a += q[static_cast<std::size_t>(c)];
      q[static_cast<std::size_t>(*it)] = nd.children.empty() ? 1.0 : a;
    }
    std::vector<int> anchor(sk.size(), -1);
    const double e = params.pipe_exponent;
    const double min_r = kMinRadiusPx * scale;
    for (int id : pre) {
      auto& nd = sk.node(id);
      const std::size_t u = static_cast<std::size_t>(id);
      if (nd.parent < 0) {
        nd.radius = trunk_r_px * scale;
        anchor[u] = id;
        continue;
      }
      const std::size_t pu = static_cast<std::size_t>(nd.parent);
      const double pr = sk.node(nd.parent).radius;
      const double y_above = nd.position.y() / scale;
      if (!is_crown[u]) {
        double r = (din_node[u] - kEdgeOffsetPx) * scale;
        if (y_above < kTrunkBandLo * hpx || (crown_only && nd.position.y() <= 0)) r = trunk_r_px * scale;
        nd.radius = std::max(min_r, std::min(r, pr));
        anchor[u] = id;
      } else {
        const int an = is_crown[pu] ? anchor[pu] : nd.parent;
        anchor[u] = an;
        const double ra = sk.node(an).radius;
        double r = ra * std::pow(q[u] / q[static_cast<std::size_t>(an)], 1.0 / e);
        r = is_twig[u] ? std::min(r, kTwigRadius * leaf_len * std::pow(q[u], 1.0 / e))
                       : std::min(r, (din_node[u] - kEdgeOffsetPx) * scale);
        nd.radius = std::max(min_r, std::min(r, pr));
      }
    }
  }
  // The trunk leaves the ground straight: the medial axis of a flared foot hooks into one of its
  // corners, so the chain above the root, up to kStraightFootWidths trunk widths or the first
  // fork (several stems keep theirs), is put on the line from the root to where it ends.
  if (!crown_only) {
    const double y_root = sk.node(root_node).position.y();
    const double reach = kStraightFootWidths * 2.0 * trunk_r_px * scale;
    std::vector<int> chain{trace_anchor};
    while (sk.node(chain.back()).children.size() == 1) {
      const int c = sk.node(chain.back()).children.front();
      chain.push_back(c);
      if (sk.node(c).position.y() - y_root >= reach) break;
    }
    const Eigen::Vector3d a = sk.node(chain.front()).position, b = sk.node(chain.back()).position;
    if (chain.size() >= 3 && b.y() > a.y()) {
      for (std::size_t k = 1; k + 1 < chain.size(); ++k) {
        Eigen::Vector3d& p = sk.node(chain[k]).position;
        const double t = std::clamp((p.y() - a.y()) / (b.y() - a.y()), 0.0, 1.0);
        p = a + t * (b - a);
      }
    }
  }
  // Smooth the medial axis's pixel staircase (chain nodes only; junctions, tips and the root stay).
  for (int pass = 0; pass < 2; ++pass) {
    std::vector<Eigen::Vector3d> pos(sk.size());
    for (std::size_t id = 0; id < sk.size(); ++id) pos[id] = sk.node(static_cast<int>(id)).position;
    for (std::size_t id = 0; id < sk.size(); ++id) {
      const auto& nd = sk.node(static_cast<int>(id));
      if (nd.parent < 0 || nd.parent == root_node || nd.children.size() != 1 || is_twig[id]) continue;
      const Eigen::Vector3d mid = 0.5 * (pos[static_cast<std::size_t>(nd.parent)] + pos[static_cast<std::size_t>(nd.children.front())]);
      sk.node(static_cast<int>(id)).position = 0.5 * (pos[id] + mid);
    }
  }

  // The tree is exactly as tall as the drawing: a twig reaches the middle of the topmost row's
  // first run (the medial axis ends a radius below the top).
  {
    const int ty = kCropMargin;
    int x0 = -1, x1 = -1;
    for (int x = 0; x < g.w; ++x)
      if (fg[g.at(x, ty)]) {
        if (x0 < 0) x0 = x;
        x1 = x;
      } else if (x0 >= 0) {
        break;
      }
    if (x0 >= 0) {
      const Eigen::Vector3d target(to_x(0.5 * (x0 + x1) + 0.5), to_y(ty + 0.5), 0.0);
      int best = -1;
      double bd = kInf;
      for (std::size_t id = 0; id < sk.size(); ++id) {
        const double d = (sk.node(static_cast<int>(id)).position - target).squaredNorm();
        if (d < bd) bd = d, best = static_cast<int>(id);
      }
      if (best >= 0 && bd > 0.25 * scale * scale) {
        const Eigen::Vector3d a = sk.node(best).position;
        const int segs = std::clamp(static_cast<int>(std::ceil(std::sqrt(bd) / (kMaxStepPx * scale))), 1, 8);
        int prev = best;
        for (int k = 1; k <= segs; ++k) {
          const Eigen::Vector3d q = a + (target - a) * (static_cast<double>(k) / segs);
          prev = sk.add_node(q, kMinRadiusPx * scale, prev);  // thin: its rings must not reach above the top
          is_crown.push_back(0);
          is_twig.push_back(1);
          din_node.push_back(0);
        }
        sk.node(prev).radius = kMinRadiusPx * scale;
      }
    }
  }

  // The medial axis stops one radius short of a drawn line's end: wood tips continue along
  // their chain by that radius while inside the silhouette.
  for (std::size_t id = 0; id < sk.size(); ++id) {
    auto& nd = sk.node(static_cast<int>(id));
    if (!nd.children.empty() || nd.parent < 0 || is_twig[id] || is_crown[id]) continue;
    const Eigen::Vector3d d = nd.position - sk.node(nd.parent).position;
    if (d.norm() < 1e-12) continue;
    const Eigen::Vector3d dir = d.normalized();
    const double reach = std::max(0.0, din_node[id] - kEdgeOffsetPx) * scale;
    for (double t = reach; t > 0.25 * reach; t *= 0.5) {
      const Eigen::Vector3d q = nd.position + t * dir;
      if (sd_px(crop_x(q.x()), crop_y(q.y())) <= -kEdgeOffsetPx) {
        const int tip = sk.add_node(q, std::max(kMinRadiusPx * scale, 0.5 * nd.radius), static_cast<int>(id));
        is_crown.push_back(0);
        is_twig.push_back(0);
        din_node.push_back(0);
        static_cast<void>(tip);
        break;
      }
    }
  }

  // Leaves on the twigs and thin ends, inside the silhouette's solid.
  FoliageOptions fo = foliage;
  fo.clip_distance = solid;
  Rng leaf_rng(options.seed ^ 0x9e3779b97f4a7c15ULL);
  out.foliage = make_foliage(sk, fo, options.season, leaf_rng);
  const auto front_sd = [&](const Eigen::Vector3d& q) { return sd_px(crop_x(q.x()), crop_y(q.y())); };
  drop_cards_outside(out.foliage, front_sd);
  const SeasonLook look = season_look(options.season);
  if (!rim.empty() && look.density > 0 && options.season != Season::Winter) {
    if (out.foliage.materials.empty()) out.foliage.materials.push_back(leaf_material());
    const double len0 = leaf_len * look.size / summer.size;
    for (const RimLeaf& r : rim) {
      // Along the outline, turned out of the front plane by at most kRimTilt, shrunk until its
      // corners are inside.
      const double tilt = leaf_rng.uniform(-kRimTilt, kRimTilt);
      const Eigen::Vector3d across = std::cos(tilt) * r.inward + std::sin(tilt) * Eigen::Vector3d::UnitZ();
      const Eigen::Vector3d normal = r.tangent.cross(across).normalized();
      const Eigen::Vector3d mid = sk.node(r.node).position;
      const Rgba8 col = leaf_color(look, leaf_rng.uniform(), leaf_rng.uniform(0.9, 1.05));
      const double flip = leaf_rng.uniform() < 0.5 ? -1.0 : 1.0;
      double len = len0 * leaf_rng.uniform(0.85, 1.15), wid = len / std::max(1.0, foliage.leaf_aspect);
      for (int attempt = 0; attempt < 4; ++attempt, len *= 0.75, wid *= 0.75) {
        const Eigen::Vector3d base = mid - 0.5 * len * flip * r.tangent, tip = mid + 0.5 * len * flip * r.tangent;
        const Eigen::Vector3d half = 0.5 * wid * across;
        bool inside = true;
        for (const Eigen::Vector3d& q : {Eigen::Vector3d(base - half), Eigen::Vector3d(base + half),
                                         Eigen::Vector3d(tip + half), Eigen::Vector3d(tip - half), Eigen::Vector3d(tip),
                                         Eigen::Vector3d(base), Eigen::Vector3d(mid + half), Eigen::Vector3d(mid - half)})
          inside = inside && front_sd(q) <= kCardSlackPx;
        if (!inside) continue;
        append_leaf_card(out.foliage, base, tip, half, normal, col);
        break;
      }
    }
    out.foliage.submeshes.clear();
    out.foliage.submeshes.push_back({0, 0, static_cast<std::uint32_t>(out.foliage.indices.size())});
  }
  out.leaf_cards = static_cast<int>(out.foliage.triangle_count() / 2);
  return out;
}

}  // namespace treerecon
