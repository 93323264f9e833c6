// Stages 3 to 6: root and axis, marker, cylinder stack, from a cleaned silhouette.
#include <algorithm>
#include <cmath>
#include <optional>

#include <Eigen/Sparse>

#include "treerecon/core/error.h"
#include "treerecon/sdf/volume.h"

namespace treerecon {

namespace {
double median(std::vector<double> v) {
  if (v.empty()) return 0;
  const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  if (v.size() % 2 == 1) return *mid;
  const double hi = *mid;
  const double lo = *std::max_element(v.begin(), mid);
  return 0.5 * (lo + hi);
}
// Loft knots at the step boundaries, one value per knot and side, linear between knots, fitted
// to every row's edge by least squares (the stack's medians per step are the L1 fit of a step
// function; a continuous piecewise-linear profile is fitted in L2, which has a linear solution)
// with a small penalty on the change of slope at each knot (in pixels: the slope change times
// the mean neighbouring piece length), so a ragged row profile does not become a saw of thin
// ridges. Where a side's step medians jump by more than kLoftBreakFraction of the half width (and
// kLoftBreakPx), the silhouette itself steps (a limb starts, a run beyond a sky gap is taken):
// that knot is split in two, the profile keeps the step there, and nowhere else. Sparse normal
// equations (banded), Eigen's LDLT.
constexpr double kLoftBendWeight = 0.5;      // per knot, relative to one row's squared error
constexpr double kLoftAnchorWeight = 1e-6;   // ties each knot to its step's median (conditioning)
constexpr double kLoftBreakFraction = 0.25;  // of the larger neighbouring half width
constexpr double kLoftBreakPx = 3.0;
template <class EdgeL, class EdgeR>
void fit_loft(std::vector<VolumePrimitive>& prims, const std::vector<std::pair<int, int>>& step_rows, const EdgeL& L,
              const EdgeR& R, double root_row, double scale, double min_r) {
  const int n = static_cast<int>(prims.size());
  if (n == 0) return;
  const auto at = [](int i) { return static_cast<std::size_t>(i); };
  std::vector<double> Y(at(n) + 1);  // knot heights, px above the root edge
  Y[0] = 0;
  for (int j = 0; j < n; ++j) Y[at(j) + 1] = root_row - step_rows[at(j)].second;
  std::vector<double> half(at(n));
  for (int j = 0; j < n; ++j) half[at(j)] = 0.5 * (prims[at(j)].left + prims[at(j)].right) / scale;
  // Returns per piece the fitted value at its bottom and top.
  const auto solve = [&](const auto& E, const auto& median_of) {
    std::vector<int> B(at(n)), T(at(n));
    std::vector<bool> shared(at(n), false);  // piece j's bottom is piece j-1's top
    int m = 0;
    for (int j = 0; j < n; ++j) {
      if (j > 0) {
        const double jump = std::abs(median_of(j) - median_of(j - 1));
        shared[at(j)] = jump <= std::max(kLoftBreakPx, kLoftBreakFraction * std::max(half[at(j)], half[at(j) - 1]));
      }
      B[at(j)] = shared[at(j)] ? T[at(j) - 1] : m++;
      T[at(j)] = m++;
    }
    std::vector<Eigen::Triplet<double>> t;
    Eigen::VectorXd b = Eigen::VectorXd::Zero(m);
    std::vector<double> anchor(at(m), 0.0);
    for (int j = 0; j < n; ++j) {
      const auto [lo, hi] = step_rows[at(j)];
      const int kb = B[at(j)], kt = T[at(j)];
      anchor[at(kb)] = anchor[at(kt)] = median_of(j);
      const double y0 = Y[at(j)], h = Y[at(j) + 1] - y0;
      for (int y = lo; y >= hi; --y) {
        const double w = (root_row - (y + 0.5) - y0) / h;  // the row's centre, 0..1 along the piece
        const double e = E(y);
        t.emplace_back(kb, kb, (1 - w) * (1 - w));
        t.emplace_back(kb, kt, (1 - w) * w);
        t.emplace_back(kt, kb, (1 - w) * w);
        t.emplace_back(kt, kt, w * w);
        b[kb] += (1 - w) * e;
        b[kt] += w * e;
      }
    }
    for (int j = 1; j < n; ++j) {
      if (!shared[at(j)]) continue;
      const double h0 = Y[at(j)] - Y[at(j) - 1], h1 = Y[at(j) + 1] - Y[at(j)], hm = 0.5 * (h0 + h1);
      const int idx[3] = {B[at(j) - 1], B[at(j)], T[at(j)]};
      const double c[3] = {hm / h0, -(hm / h0 + hm / h1), hm / h1};
      for (int u = 0; u < 3; ++u)
        for (int v = 0; v < 3; ++v) t.emplace_back(idx[u], idx[v], kLoftBendWeight * c[u] * c[v]);
    }
    for (int k = 0; k < m; ++k) {
      t.emplace_back(k, k, kLoftAnchorWeight);
      b[k] += kLoftAnchorWeight * anchor[at(k)];
    }
    Eigen::SparseMatrix<double> A(m, m);
    A.setFromTriplets(t.begin(), t.end());
    Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> ldlt(A);
    Eigen::VectorXd v = ldlt.solve(b);
    if (ldlt.info() != Eigen::Success || !v.allFinite()) {  // cannot happen with the anchor; keep the steps
      for (int k = 0; k < m; ++k) v[k] = anchor[at(k)];
    }
    std::vector<std::pair<double, double>> out(at(n));
    for (int j = 0; j < n; ++j) out[at(j)] = {v[B[at(j)]], v[T[at(j)]]};
    return out;
  };
  const auto l = solve(L, [&](int j) { return prims[at(j)].left / scale; });
  const auto r = solve(R, [&](int j) { return prims[at(j)].right / scale; });
  const auto floor_width = [&](double& a, double& c) {  // the steps' floor: never thinner than min_r
    if (a + c < min_r) {
      const double d = 0.5 * (min_r - (a + c));
      a += d;
      c += d;
    }
  };
  for (int j = 0; j < n; ++j) {
    auto [lb, lt] = l[at(j)];
    auto [rb, rt] = r[at(j)];
    floor_width(lb, rb);
    floor_width(lt, rt);
    auto& p = prims[at(j)];
    p.left = lb * scale;
    p.right = rb * scale;
    p.left_top = lt * scale;
    p.right_top = rt * scale;
  }
}
}  // namespace

SilhouetteAnalysis analyse_silhouette(const Mask& mask, const std::string& source, EdgeRule edges) {
  SilhouetteAnalysis a;
  const int W = mask.width, H = mask.height;
  std::vector<int> lo(static_cast<std::size_t>(H), -1), hi(static_cast<std::size_t>(H), -1), cnt(static_cast<std::size_t>(H), 0);
  a.top = H;
  a.bottom = -1;
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x)
      if (mask.at(x, y)) {
        if (lo[static_cast<std::size_t>(y)] < 0) lo[static_cast<std::size_t>(y)] = x;
        hi[static_cast<std::size_t>(y)] = x;
        ++cnt[static_cast<std::size_t>(y)];
        a.top = std::min(a.top, y);
        a.bottom = std::max(a.bottom, y);
      }
  if (a.bottom < 0) throw InputError(source, "the silhouette is empty");
  const int hs = a.bottom - a.top + 1;
  if (hs < 8) throw InputError(source, "the silhouette is only " + std::to_string(hs) + " rows high");

  // Root: a window slid over the lowest 15 % of the silhouette finds the narrowest section of the
  // smoothed width profile (the trunk, above flare and ground clutter); the root is the centroid
  // of the lowest window's pixels within reach of that trunk section. The axis is vertical
  // through it (more robust than PCA or the major axis for crowns wider than tall).
  const int win = std::max(3, static_cast<int>(std::lround(0.03 * hs)));
  const auto window_width = [&](int y_bottom) {
    double s = 0;
    int n = 0;
    for (int y = y_bottom; y > y_bottom - win && y >= a.top; --y, ++n) s += cnt[static_cast<std::size_t>(y)];
    return n > 0 ? s / n : 0.0;
  };
  int narrow = a.bottom;
  double narrow_w = window_width(a.bottom);
  for (int y = a.bottom; y >= a.bottom - std::max(win, static_cast<int>(0.15 * hs)) && y - win + 1 >= a.top; --y) {
    const double w = window_width(y);
    if (w < narrow_w) {
      narrow_w = w;
      narrow = y;
    }
  }
  double trunk_cx = 0;
  {
    double s = 0;
    int n = 0;
    for (int y = narrow; y > narrow - win && y >= a.top; --y)
      for (int x = lo[static_cast<std::size_t>(y)]; x <= hi[static_cast<std::size_t>(y)]; ++x)
        if (mask.at(x, y)) {
          s += x + 0.5;
          ++n;
        }
    trunk_cx = n ? s / n : 0.5 * (lo[static_cast<std::size_t>(narrow)] + hi[static_cast<std::size_t>(narrow)] + 1);
  }
  {
    const double reach = std::max(2.0, 1.5 * narrow_w);
    double s = 0, wsum = 0;
    int n = 0;
    for (int y = a.bottom; y > a.bottom - win && y >= a.top; --y) {
      int row_n = 0;
      for (int x = std::max(0, static_cast<int>(trunk_cx - reach)); x <= std::min(W - 1, static_cast<int>(trunk_cx + reach)); ++x)
        if (mask.at(x, y)) {
          s += x + 0.5;
          ++n;
          ++row_n;
        }
      wsum += row_n;
    }
    a.axis_x = n ? s / n : trunk_cx;
    a.root_width_px = wsum / win;
  }
  if (a.root_width_px <= 0) a.root_width_px = narrow_w;

  // Marker: the first row above the root where the smoothed width exceeds the trunk's clearly
  // (twice the trunk, and by a tenth of the widest row).
  double max_w = 0;
  for (int y = a.top; y <= a.bottom; ++y) max_w = std::max(max_w, static_cast<double>(cnt[static_cast<std::size_t>(y)]));
  const double trunk_w = std::max(1.0, narrow_w);
  a.marker_row = a.top;
  for (int y = narrow; y >= a.top; --y) {
    const double wide = std::max(2.0 * trunk_w, trunk_w + 0.1 * max_w);
    if (window_width(y) > wide) {
      // The first wide row inside the window is the crown's lowest row; the marker is its lower edge.
      int first = y;
      while (first > a.top && cnt[static_cast<std::size_t>(first)] <= wide) --first;
      a.marker_row = std::min(narrow, first + 1);
      break;
    }
  }

  // Radii per row. Each row becomes one interval [axis - l, axis + r]; the interval need not
  // contain the axis (l or r < 0), so the rows follow a moving centre: a leaning or curved trunk,
  // a stem beside the axis. Outer: the outermost mask pixels. Fit: the intervals maximise the front
  // IoU sum(inter) / sum(union) over all rows, by Dinkelbach's iteration (1967): for the current
  // ratio lambda, each row independently takes its contiguous run of maximum sum(w), w = 1 on the
  // mask and -lambda off it (Kadane's scan); lambda becomes the new ratio, until it stops rising.
  const double ax = a.axis_x;
  std::vector<int> left_x(static_cast<std::size_t>(H), 0), right_x(static_cast<std::size_t>(H), 0);  // chosen first / one-past-last pixel
  long long total = 0;
  for (int y = a.top; y <= a.bottom; ++y) total += cnt[static_cast<std::size_t>(y)];
  const auto ratio = [&] {
    long long inter = 0, sky = 0;
    for (int y = a.top; y <= a.bottom; ++y) {
      const std::size_t yi = static_cast<std::size_t>(y);
      if (right_x[yi] <= left_x[yi]) continue;
      for (int x = left_x[yi]; x < right_x[yi]; ++x) (mask.at(x, y) ? inter : sky) += 1;
    }
    return static_cast<double>(inter) / static_cast<double>(total + sky);
  };
  for (int y = a.top; y <= a.bottom; ++y) {
    const std::size_t yi = static_cast<std::size_t>(y);
    if (cnt[yi] == 0) continue;  // an empty row: an empty interval
    left_x[yi] = lo[yi];
    right_x[yi] = hi[yi] + 1;
  }
  double lambda = ratio();
  if (edges == EdgeRule::Fit) {
    for (int it = 0; it < 50; ++it) {
      std::vector<int> nl(left_x), nr(right_x);
      for (int y = a.top; y <= a.bottom; ++y) {
        const std::size_t yi = static_cast<std::size_t>(y);
        if (cnt[yi] == 0) continue;
        double s = 0, best = -1e300;
        int start = lo[yi];
        for (int x = lo[yi]; x <= hi[yi]; ++x) {
          if (s <= 0) s = 0, start = x;
          s += mask.at(x, y) ? 1.0 : -lambda;
          if (s > best) best = s, nl[yi] = start, nr[yi] = x + 1;
        }
      }
      std::swap(nl, left_x);
      std::swap(nr, right_x);
      const double next = ratio();
      if (next <= lambda + 1e-12) {
        if (next < lambda) std::swap(nl, left_x), std::swap(nr, right_x);  // keep the better one
        break;
      }
      lambda = next;
    }
  }
  a.iou_rows = ratio();
  for (int y = a.top; y <= a.bottom; ++y) {
    const std::size_t yi = static_cast<std::size_t>(y);
    const bool empty_row = cnt[yi] == 0;
    a.left_px.push_back(empty_row ? 0.0 : ax - left_x[yi]);
    a.right_px.push_back(empty_row ? 0.0 : right_x[yi] - ax);
  }
  if (a.top == 0) a.cut_sides.push_back("top");
  if (a.bottom == H - 1) a.cut_sides.push_back("bottom");
  bool left = false, right = false;
  for (int y = a.top; y <= a.bottom; ++y) {
    left = left || mask.at(0, y);
    right = right || mask.at(W - 1, y);
  }
  if (left) a.cut_sides.push_back("left");
  if (right) a.cut_sides.push_back("right");
  a.complete = a.cut_sides.empty();
  return a;
}

Volume build_volume(const Mask& mask, const VolumeOptions& options, const std::string& source, Report* report,
                    SilhouetteAnalysis* analysis_out) {
  if (!(options.height_m > 0) || !std::isfinite(options.height_m)) throw InputError(source, "--height must be > 0");
  std::optional<Report::Stage> st;
  if (report) st.emplace(*report, "axis");
  SilhouetteAnalysis a = analyse_silhouette(mask, source, options.edges);
  st.reset();
  if (report) st.emplace(*report, "stack");
  const int hs = a.bottom - a.top + 1;
  const double scale = options.height_m / hs;
  const double root_row = a.bottom + 1.0;  // bottom edge of the lowest row
  const auto L = [&](int y) { return a.left_px[static_cast<std::size_t>(y - a.top)]; };
  const auto R = [&](int y) { return a.right_px[static_cast<std::size_t>(y - a.top)]; };

  // Walk up the axis. Each step's radii are the medians of its rows (least absolute area error).
  std::vector<VolumePrimitive> prims;
  std::vector<double> steps;
  std::vector<std::pair<int, int>> step_rows;  // per step: its lowest and highest image row
  const double min_r = 0.25;  // px: keeps a primitive where the silhouette is entirely one side
  for (int y = a.bottom; y >= a.top;) {
    int n = 0;
    if (options.step_px > 0) {
      n = std::max(1, static_cast<int>(std::lround(options.step_px)));
    } else {
      // The smaller radius; a row beside the axis (l or r < 0): its half width.
      const double nearest = std::min(L(y), R(y));
      n = std::max(1, static_cast<int>(std::floor(nearest > 0 ? nearest : 0.5 * (L(y) + R(y)))));
    }
    const int y_end_max = std::max(a.top, y - n + 1);
    int y_end = y;
    if (options.step_px <= 0) {
      // Radius mode: the step also ends where an edge has moved by more than the tolerance.
      const double half = 0.5 * (L(y) + R(y));
      const double tl = std::max(1.0, options.edge_tolerance * std::max(L(y), half)),
                   tr = std::max(1.0, options.edge_tolerance * std::max(R(y), half));
      while (y_end - 1 >= y_end_max && std::abs(L(y_end - 1) - L(y)) <= tl && std::abs(R(y_end - 1) - R(y)) <= tr) --y_end;
    } else {
      y_end = y_end_max;
    }
    std::vector<double> ls, rs;
    for (int k = y; k >= y_end; --k) {
      ls.push_back(L(k));
      rs.push_back(R(k));
    }
    double l = median(ls), r = median(rs);
    if (l + r < min_r) {
      l = std::max(l, 0.5 * min_r);
      r = std::max(r, 0.5 * min_r);
    }
    VolumePrimitive p;
    p.y0 = (root_row - (y + 1)) * scale;
    p.y1 = (root_row - y_end) * scale;
    p.left = l * scale;
    p.right = r * scale;
    prims.push_back(p);
    steps.push_back(p.y1 - p.y0);
    step_rows.emplace_back(y, y_end);
    y = y_end - 1;
  }
  // Keep y0 exactly equal to the previous y1 (no gaps from rounding).
  for (std::size_t i = 1; i < prims.size(); ++i) prims[i].y0 = prims[i - 1].y1;
  if (options.kind == PrimitiveKind::Loft) fit_loft(prims, step_rows, L, R, root_row, scale, min_r);
  double blend = options.blend_m;
  // A stack: the median step height smooths the staircase's inner corners (measured to keep the
  // front IoU). A loft has no staircase, and a smooth minimum would bulge at its seams.
  if (blend < 0) blend = options.kind == PrimitiveKind::Loft ? 0.0 : median(steps);
  Volume v(std::move(prims), options.kind, blend, options.asymmetry, source);
  v.scale_m_per_px = scale;
  v.marker_height = (root_row - a.marker_row) * scale;
  v.trunk_radius_m = 0.5 * a.root_width_px * scale;
  v.silhouette_complete = a.complete;
  v.cut_sides = a.cut_sides;
  v.source.width = mask.width;
  v.source.height = mask.height;
  v.source.axis_px = a.axis_x;
  v.source.root_row_px = root_row;
  v.source.marker_row_px = a.marker_row;
  if (analysis_out) *analysis_out = std::move(a);
  return v;
}

}  // namespace treerecon
