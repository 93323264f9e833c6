// Tree silhouettes from photos and masks.
#include "treerecon/image/mask.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <optional>
#include <array>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "treerecon/core/error.h"

namespace treerecon {

namespace {

// A blob this close to the tree (a part of the kept silhouette's height) is part of it.
constexpr double kAttachGap = 0.15;
// Drawn masks: background holes smaller than this part of the silhouette's area are filled.
constexpr double kHoleFraction = 0.0005;
// An anti-aliased or RGB mask: (nearly) every pixel grey, most of them near black or white.
constexpr double kSoftMaskGrey = 0.99, kSoftMaskBinary = 0.85;
constexpr int kGreyChroma = 16, kBinaryMargin = 32;

cv::Mat as_mat(const Mask& m) {
  return cv::Mat(m.height, m.width, CV_8UC1, const_cast<std::uint8_t*>(m.pixels.data())).clone();
}
Mask from_mat(const cv::Mat& m) {
  Mask out(m.cols, m.rows);
  for (int y = 0; y < m.rows; ++y) {
    const std::uint8_t* row = m.ptr<std::uint8_t>(y);
    for (int x = 0; x < m.cols; ++x) out.set(x, y, row[x] != 0);
  }
  return out;
}
int odd(double v) {
  int k = std::max(1, static_cast<int>(std::lround(v)));
  return k % 2 == 0 ? k + 1 : k;
}

float median_of(std::vector<float>& v) {
  if (v.empty()) return 0.0f;
  const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

// Otsu's threshold (Otsu 1979) of values in [0, hi], on a 256-bin histogram.
double otsu(const cv::Mat& values, double hi) {
  cv::Mat q;
  values.convertTo(q, CV_8U, 255.0 / hi);
  cv::Mat dummy;
  const double t = cv::threshold(q, dummy, 0, 255, cv::THRESH_BINARY | cv::THRESH_OTSU);
  return t * hi / 255.0;
}

// An anti-aliased or RGB-saved drawn mask: grey everywhere and mostly black or white (photos,
// even greyscale ones, have far fewer near-binary pixels; see docs/volume.md).
bool looks_like_soft_mask(const RgbImage& img) {
  if (img.empty()) return false;
  std::size_t grey = 0, binary = 0;
  const std::size_t n = img.pixels.size() / 3;
  for (std::size_t i = 0; i < n; ++i) {
    const int r = img.pixels[3 * i], g = img.pixels[3 * i + 1], b = img.pixels[3 * i + 2];
    if (std::max({r, g, b}) - std::min({r, g, b}) > kGreyChroma) continue;
    ++grey;
    const int v = (r + g + b) / 3;
    binary += (v <= kBinaryMargin || v >= 255 - kBinaryMargin) ? 1 : 0;
  }
  return static_cast<double>(grey) >= kSoftMaskGrey * static_cast<double>(n) &&
         static_cast<double>(binary) >= kSoftMaskBinary * static_cast<double>(n);
}

}  // namespace

Mask keep_grounded_component(const Mask& mask, int tolerance_px, std::vector<std::string>& warnings, int* components) {
  cv::Mat m = as_mat(mask);
  cv::Mat labels, stats, centroids;
  const int n = cv::connectedComponentsWithStats(m, labels, stats, centroids, 8, CV_32S);
  std::size_t total = 0;
  for (int i = 1; i < n; ++i) total += static_cast<std::size_t>(stats.at<int>(i, cv::CC_STAT_AREA));
  if (total == 0) {
    if (components) *components = 0;
    return mask;
  }
  // The ground: the lowest row of any significant component (specks do not count).
  const auto significant = [&](int i) { return static_cast<double>(stats.at<int>(i, cv::CC_STAT_AREA)) >= 0.01 * static_cast<double>(total); };
  int ground = -1, count = 0;
  for (int i = 1; i < n; ++i) {
    if (!significant(i)) continue;
    ++count;
    ground = std::max(ground, stats.at<int>(i, cv::CC_STAT_TOP) + stats.at<int>(i, cv::CC_STAT_HEIGHT) - 1);
  }
  if (components) *components = count;
  int best = -1;
  for (int i = 1; i < n; ++i) {
    if (!significant(i)) continue;
    const int bottom = stats.at<int>(i, cv::CC_STAT_TOP) + stats.at<int>(i, cv::CC_STAT_HEIGHT) - 1;
    if (bottom < ground - tolerance_px) continue;
    if (best < 0 || stats.at<int>(i, cv::CC_STAT_AREA) > stats.at<int>(best, cv::CC_STAT_AREA)) best = i;
  }
  // Foliage masses drawn apart from the stem (a crown floating over its trunk, blobs beside it)
  // belong to the tree when they are close to it: within kAttachGap of the kept part's height.
  // Grounded components are other trees and are never attached.
  std::vector<std::uint8_t> keep(static_cast<std::size_t>(n), 0);
  keep[static_cast<std::size_t>(best)] = 1;
  bool others = false;
  for (int i = 1; i < n; ++i) others = others || (i != best && significant(i));
  for (bool grew = others; grew;) {
    grew = false;
    int top = mask.height, bottom = -1;
    for (int i = 1; i < n; ++i)
      if (keep[static_cast<std::size_t>(i)]) {
        top = std::min(top, stats.at<int>(i, cv::CC_STAT_TOP));
        bottom = std::max(bottom, stats.at<int>(i, cv::CC_STAT_TOP) + stats.at<int>(i, cv::CC_STAT_HEIGHT) - 1);
      }
    const double gap = kAttachGap * (bottom - top + 1);
    cv::Mat outside(labels.size(), CV_8U);
    for (int y = 0; y < labels.rows; ++y)
      for (int x = 0; x < labels.cols; ++x) outside.at<std::uint8_t>(y, x) = keep[static_cast<std::size_t>(labels.at<int>(y, x))] ? 0 : 255;
    cv::Mat dist;
    cv::distanceTransform(outside, dist, cv::DIST_L2, cv::DIST_MASK_PRECISE);
    std::vector<float> nearest(static_cast<std::size_t>(n), std::numeric_limits<float>::max());
    for (int y = 0; y < labels.rows; ++y)
      for (int x = 0; x < labels.cols; ++x) {
        const int l = labels.at<int>(y, x);
        if (l > 0) nearest[static_cast<std::size_t>(l)] = std::min(nearest[static_cast<std::size_t>(l)], dist.at<float>(y, x));
      }
    for (int i = 1; i < n; ++i) {
      if (keep[static_cast<std::size_t>(i)] || !significant(i)) continue;
      const int b = stats.at<int>(i, cv::CC_STAT_TOP) + stats.at<int>(i, cv::CC_STAT_HEIGHT) - 1;
      if (b >= ground - tolerance_px) continue;
      if (nearest[static_cast<std::size_t>(i)] <= gap) keep[static_cast<std::size_t>(i)] = 1, grew = true;
    }
  }
  int dropped = 0, dropped_area = 0, kept_area = 0;
  for (int i = 1; i < n; ++i) {
    if (keep[static_cast<std::size_t>(i)]) kept_area += stats.at<int>(i, cv::CC_STAT_AREA);
    if (keep[static_cast<std::size_t>(i)] || !significant(i)) continue;
    ++dropped;
    dropped_area = std::max(dropped_area, stats.at<int>(i, cv::CC_STAT_AREA));
  }
  if (dropped > 0)
    warnings.push_back("kept the silhouette that reaches the ground (" + std::to_string(kept_area) +
                       " px); dropped " + std::to_string(dropped) + " separate blob(s), the largest " +
                       std::to_string(dropped_area) + " px");
  Mask out(mask.width, mask.height);
  for (int y = 0; y < labels.rows; ++y) {
    const int* row = labels.ptr<int>(y);
    for (int x = 0; x < labels.cols; ++x) out.set(x, y, keep[static_cast<std::size_t>(row[x])] != 0);
  }
  return out;
}

Mask clean_mask(const Mask& mask, double strength, const std::string& source, std::vector<std::string>& warnings,
                int* components) {
  const std::size_t area = mask.count();
  const double frac = static_cast<double>(area) / static_cast<double>(std::max<std::size_t>(1, mask.pixels.size()));
  if (area == 0) throw InputError(source, "the mask is empty (all black): no tree silhouette");
  if (frac > 0.97) throw InputError(source, "the mask is all white (" + std::to_string(static_cast<int>(frac * 100)) +
                                            " % foreground): no tree silhouette against a background");
  cv::Mat m = as_mat(mask);
  int top = mask.height, bottom = -1;
  for (int y = 0; y < mask.height; ++y)
    for (int x = 0; x < mask.width; ++x)
      if (mask.at(x, y)) {
        top = std::min(top, y);
        bottom = std::max(bottom, y);
      }
  const double h = bottom - top + 1;
  // Closing fills holes between twigs and leaves, opening removes hairs and specks, the median
  // smooths the ragged edge, so radii measured row by row follow the crown's envelope.
  const auto ellipse = [](int k) { return cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(k, k)); };
  if (strength > 0) {
    cv::morphologyEx(m, m, cv::MORPH_CLOSE, ellipse(odd(std::max(3.0, 0.025 * h * strength))));
    cv::morphologyEx(m, m, cv::MORPH_OPEN, ellipse(odd(std::max(3.0, 0.006 * h * strength))));
    cv::medianBlur(m, m, std::min(9, odd(std::max(3.0, 0.008 * h * strength))));
  } else {
    // Drawn masks keep every pixel of the drawing (twigs one pixel wide included): specks are
    // dropped by component (keep_grounded_component) and only pinholes are filled, so drawn
    // gaps in the crown stay.
    cv::Mat holes = m == 0, labels, st, centroids;
    const int nh = cv::connectedComponentsWithStats(holes, labels, st, centroids, 4, CV_32S);
    const double max_hole = std::max(4.0, kHoleFraction * static_cast<double>(area));
    std::vector<std::uint8_t> fill(static_cast<std::size_t>(nh), 0);
    for (int i = 1; i < nh; ++i) {
      const int x0 = st.at<int>(i, cv::CC_STAT_LEFT), y0 = st.at<int>(i, cv::CC_STAT_TOP);
      const bool border = x0 == 0 || y0 == 0 || x0 + st.at<int>(i, cv::CC_STAT_WIDTH) == m.cols ||
                          y0 + st.at<int>(i, cv::CC_STAT_HEIGHT) == m.rows;
      fill[static_cast<std::size_t>(i)] = !border && st.at<int>(i, cv::CC_STAT_AREA) <= max_hole ? 1 : 0;
    }
    for (int y = 0; y < m.rows; ++y)
      for (int x = 0; x < m.cols; ++x)
        if (fill[static_cast<std::size_t>(labels.at<int>(y, x))]) m.at<std::uint8_t>(y, x) = 255;
  }
  Mask cleaned = keep_grounded_component(from_mat(m), std::max(2, static_cast<int>(0.02 * h)), warnings, components);
  const std::size_t kept = cleaned.count();
  int ktop = cleaned.height, kbottom = -1;
  for (int y = 0; y < cleaned.height; ++y)
    for (int x = 0; x < cleaned.width; ++x)
      if (cleaned.at(x, y)) {
        ktop = std::min(ktop, y);
        kbottom = std::max(kbottom, y);
      }
  if (kept < 100 || kbottom - ktop + 1 < 16)
    throw InputError(source, "the silhouette is too small (" + std::to_string(kept) + " px, " +
                                 std::to_string(std::max(0, kbottom - ktop + 1)) +
                                 " rows); need at least 100 px and 16 rows");
  return cleaned;
}

Mask segment_photo(const RgbImage& photo, const std::string& source, const MaskOptions& options,
                   std::vector<std::string>& warnings) {
  if (photo.width < 16 || photo.height < 16)
    throw InputError(source, "the photo is too small (" + std::to_string(photo.width) + "x" + std::to_string(photo.height) +
                                 "); need at least 16x16 pixels");
  const cv::Mat full(photo.height, photo.width, CV_8UC3, const_cast<std::uint8_t*>(photo.pixels.data()));
  const double s = std::min(1.0, static_cast<double>(options.work_size) / std::max(photo.width, photo.height));
  cv::Mat small;
  if (s < 1.0)
    cv::resize(full, small, cv::Size(std::max(16, static_cast<int>(std::lround(photo.width * s))),
                                     std::max(16, static_cast<int>(std::lround(photo.height * s)))), 0, 0, cv::INTER_AREA);
  else
    small = full.clone();
  cv::GaussianBlur(small, small, cv::Size(3, 3), 0);
  const int W = small.cols, H = small.rows;
  cv::Mat lab;
  small.convertTo(lab, CV_32FC3, 1.0 / 255.0);
  cv::cvtColor(lab, lab, cv::COLOR_RGB2Lab);  // L in [0, 100], a, b about [-127, 127]

  // --- Sky model: robust colour of the top band, then tracked row by row down the photo
  // (skies are vertical gradients), Mahalanobis distance with a diagonal covariance.
  const int band = std::max(3, H / 16);
  std::array<std::vector<float>, 3> ch;
  for (int y = 0; y < band; ++y)
    for (int x = 0; x < W; ++x) {
      const auto& p = lab.at<cv::Vec3f>(y, x);
      for (int c = 0; c < 3; ++c) ch[static_cast<std::size_t>(c)].push_back(p[c]);
    }
  cv::Vec3f med, sig;
  const float floor_sig[3] = {1.5f, 1.0f, 1.0f};
  for (int c = 0; c < 3; ++c) {
    auto v = ch[static_cast<std::size_t>(c)];
    med[c] = median_of(v);
    for (auto& x : v) x = std::abs(x - med[c]);
    sig[c] = std::max(floor_sig[c], 1.4826f * median_of(v));
  }
  if (sig[0] > 15.0f || sig[1] > 12.0f || sig[2] > 12.0f)
    throw InputError(source, "no tree found: the top of the photo is not a uniform sky (colour spread L " +
                                 std::to_string(static_cast<int>(sig[0])) +
                                 "); photograph the tree against the sky, or pass a mask");
  std::size_t seeds = 0;
  for (std::size_t i = 0; i < ch[0].size(); ++i) {
    double d2 = 0;
    for (int c = 0; c < 3; ++c) {
      const double z = (ch[static_cast<std::size_t>(c)][i] - med[c]) / (3.0 * sig[c]);
      d2 += z * z;
    }
    seeds += d2 < 1.0 ? 1 : 0;
  }
  if (seeds < ch[0].size() * 3 / 10)
    throw InputError(source, "no tree found: no sky along the top of the photo; photograph the tree against the sky, or pass a mask");

  std::vector<cv::Vec3f> mu(static_cast<std::size_t>(H), med);
  cv::Mat dist(H, W, CV_32F);
  const auto distance_rows = [&](const cv::Vec3f& sg) {
    for (int y = 0; y < H; ++y) {
      const cv::Vec3f m = mu[static_cast<std::size_t>(y)];
      float* d = dist.ptr<float>(y);
      const cv::Vec3f* p = lab.ptr<cv::Vec3f>(y);
      for (int x = 0; x < W; ++x) {
        const float a = (p[x][0] - m[0]) / sg[0], b = (p[x][1] - m[1]) / sg[1], c = (p[x][2] - m[2]) / sg[2];
        d[x] = std::sqrt(a * a + b * b + c * c);
      }
    }
  };
  // Track the row colour from top to bottom: each row's sky is the median of its pixels close to
  // the previous row's sky colour.
  const auto track = [&](const cv::Vec3f& sg, float accept) {
    cv::Vec3f prev = med;
    const int min_count = std::max(3, W / 50);
    std::array<std::vector<float>, 3> rowv;
    for (int y = 0; y < H; ++y) {
      for (auto& v : rowv) v.clear();
      const cv::Vec3f* p = lab.ptr<cv::Vec3f>(y);
      for (int x = 0; x < W; ++x) {
        const float a = (p[x][0] - prev[0]) / sg[0], b = (p[x][1] - prev[1]) / sg[1], c = (p[x][2] - prev[2]) / sg[2];
        if (a * a + b * b + c * c < accept * accept)
          for (int k = 0; k < 3; ++k) rowv[static_cast<std::size_t>(k)].push_back(p[x][k]);
      }
      if (static_cast<int>(rowv[0].size()) >= min_count) {
        cv::Vec3f m;
        for (int k = 0; k < 3; ++k) m[k] = median_of(rowv[static_cast<std::size_t>(k)]);
        prev = 0.5f * prev + 0.5f * m;  // damped: one cloud row does not drag the model away
      }
      mu[static_cast<std::size_t>(y)] = prev;
    }
  };
  track(sig, 4.0f);
  // Residual spread of the sky about its row model, from the confident sky pixels.
  distance_rows(sig);
  {
    std::array<std::vector<float>, 3> res;
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x)
        if (dist.at<float>(y, x) < 3.0f) {
          const auto& p = lab.at<cv::Vec3f>(y, x);
          for (int c = 0; c < 3; ++c) res[static_cast<std::size_t>(c)].push_back(std::abs(p[c] - mu[static_cast<std::size_t>(y)][c]));
        }
    for (int c = 0; c < 3; ++c) sig[c] = std::max(floor_sig[c], 1.4826f * median_of(res[static_cast<std::size_t>(c)]));
  }
  track(sig, 4.0f);
  distance_rows(sig);
  const double dmax = 20.0;
  cv::Mat dclip;
  cv::min(dist, dmax, dclip);
  const double T = std::clamp(otsu(dclip, dmax), 3.5, 12.0);

  cv::Mat sky = dist < T;  // 255 = sky
  // --- Ground: the non-sky region connected to the bottom edge after a horizontal opening
  // wider than a trunk (which cuts the tree off the ground); the ground line is its top per
  // column, lightly median filtered. Sky-coloured shadows on snow are holes below that line.
  const std::size_t sky_count = static_cast<std::size_t>(cv::countNonZero(sky));
  if (sky_count < static_cast<std::size_t>(W) * static_cast<std::size_t>(H) / 10)
    throw InputError(source, "no tree found: less than 10 % of the photo is sky-coloured");
  std::vector<int> ground(static_cast<std::size_t>(W), H);
  {
    cv::Mat nonsky = ~sky, wide;
    cv::morphologyEx(nonsky, wide, cv::MORPH_OPEN, cv::getStructuringElement(cv::MORPH_RECT, cv::Size(std::max(5, W / 10) | 1, 1)));
    cv::Mat labels;
    const int n = cv::connectedComponents(wide, labels, 8, CV_32S);
    std::vector<char> bottom(static_cast<std::size_t>(n), 0);
    for (int x = 0; x < W; ++x)
      if (wide.at<std::uint8_t>(H - 1, x)) bottom[static_cast<std::size_t>(labels.at<int>(H - 1, x))] = 1;
    std::vector<int> g0(static_cast<std::size_t>(W), H);
    for (int x = 0; x < W; ++x)
      for (int y = 0; y < H; ++y)
        if (wide.at<std::uint8_t>(y, x) && bottom[static_cast<std::size_t>(labels.at<int>(y, x))]) {
          g0[static_cast<std::size_t>(x)] = y;
          break;
        }
    const int half = std::max(1, W / 60);
    for (int x = 0; x < W; ++x) {
      std::vector<int> win;
      for (int k = std::max(0, x - half); k <= std::min(W - 1, x + half); ++k) win.push_back(g0[static_cast<std::size_t>(k)]);
      const auto mid = win.begin() + static_cast<std::ptrdiff_t>(win.size() / 2);
      std::nth_element(win.begin(), mid, win.end());
      ground[static_cast<std::size_t>(x)] = *mid;
    }
  }

  // Clouds: under a blue sky, pixels above the ground line that are brighter and greyer than
  // the sky are clouds, not tree. Under grey or sunset skies this test is off: there white or
  // pale is tree (frost, snow, a birch trunk).
  const bool blue_sky = med[2] < -20.0f && std::hypot(med[1], med[2]) >= 25.0f;
  for (int y = 0; y < H && blue_sky; ++y) {
    const cv::Vec3f m = mu[static_cast<std::size_t>(y)];
    const float sky_chroma = std::hypot(m[1], m[2]);
    for (int x = 0; x < W; ++x) {
      if (y >= ground[static_cast<std::size_t>(x)]) continue;
      const auto& p = lab.at<cv::Vec3f>(y, x);
      const float chroma = std::hypot(p[1], p[2]);
      if (p[0] > m[0] + 3.0f * sig[0] && chroma < 0.6f * sky_chroma) sky.at<std::uint8_t>(y, x) = 255;
    }
  }

  // --- Candidate tree: not sky, above the ground line; keep the largest grounded component.
  cv::Mat cand(H, W, CV_8U, cv::Scalar(0));
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x)
      if (!sky.at<std::uint8_t>(y, x) && y < ground[static_cast<std::size_t>(x)]) cand.at<std::uint8_t>(y, x) = 255;
  // Closing, not opening: frosted or leafless crowns are twigs one or two pixels wide.
  cv::morphologyEx(cand, cand, cv::MORPH_CLOSE, cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(3, 3)));
  const int tol = std::max(2, H / 50);
  const auto pick = [&](const cv::Mat& m, int* n_significant) {
    cv::Mat labels, stats, centroids;
    const int n = cv::connectedComponentsWithStats(m, labels, stats, centroids, 8, CV_32S);
    std::vector<char> grounded(static_cast<std::size_t>(n), 0);
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x) {
        const int l = labels.at<int>(y, x);
        if (l > 0 && y >= ground[static_cast<std::size_t>(x)] - tol) grounded[static_cast<std::size_t>(l)] = 1;
      }
    int best = -1, sig_count = 0;
    for (int i = 1; i < n; ++i) {
      if (stats.at<int>(i, cv::CC_STAT_AREA) >= W * H / 1000) ++sig_count;
      if (!grounded[static_cast<std::size_t>(i)]) continue;
      if (best < 0 || stats.at<int>(i, cv::CC_STAT_AREA) > stats.at<int>(best, cv::CC_STAT_AREA)) best = i;
    }
    if (n_significant) *n_significant = sig_count;
    cv::Mat out = (labels == best) & (best > 0 ? 255 : 0);
    return std::make_pair(out, best > 0 ? stats.at<int>(best, cv::CC_STAT_HEIGHT) : 0);
  };
  // Twigs of a leafless or frosted crown are many fragments: components are chosen on a
  // closing at 2 % of the photo height, which joins them into the crown they belong to.
  const auto join = cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(odd(0.02 * H), odd(0.02 * H)));
  cv::Mat joined;
  cv::morphologyEx(cand, joined, cv::MORPH_CLOSE, join);
  int n_sig = 0;
  auto [tree, tree_h] = pick(joined, &n_sig);
  const int tree_area = cv::countNonZero(tree);
  if (tree_area < W * H / 300 || tree_h < H / 12)
    throw InputError(source, "no tree found: nothing large enough stands on the ground against the sky (largest " +
                                 std::to_string(tree_area) + " of " + std::to_string(W * H) + " working pixels)");
  if (n_sig > 1) warnings.push_back(std::to_string(n_sig - 1) + " other object(s) besides the tree were found in the photo and ignored");

  // --- GrabCut (Rother et al. 2004) on a box around the tree: colour-confident pixels are
  // fixed, the uncertain band between the two Otsu classes is decided by the graph cut.
  if (options.grabcut_iterations > 0) {
    const cv::Rect bb = cv::boundingRect(tree);
    const int mx = std::max(4, bb.width / 8), my = std::max(4, bb.height / 8);
    const cv::Rect roi = cv::Rect(bb.x - mx, bb.y - my, bb.width + 2 * mx, bb.height + 2 * my) & cv::Rect(0, 0, W, H);
    cv::Mat gc(H, W, CV_8U, cv::Scalar(cv::GC_BGD));
    for (int y = roi.y; y < roi.y + roi.height; ++y)
      for (int x = roi.x; x < roi.x + roi.width; ++x) {
        const float d = dist.at<float>(y, x);
        const bool below = y >= ground[static_cast<std::size_t>(x)];
        std::uint8_t v;
        if (tree.at<std::uint8_t>(y, x))
          v = d > 2.0 * T ? cv::GC_FGD : cv::GC_PR_FGD;
        else if (below || (sky.at<std::uint8_t>(y, x) && d < 0.5 * T))
          v = cv::GC_BGD;
        else
          v = cv::GC_PR_BGD;
        gc.at<std::uint8_t>(y, x) = v;
      }
    cv::Mat bgd, fgd;
    cv::Mat img8;
    small.copyTo(img8);
    try {
      cv::grabCut(img8(roi), gc(roi), cv::Rect(), bgd, fgd, options.grabcut_iterations, cv::GC_INIT_WITH_MASK);
    } catch (const cv::Exception&) {
      // Degenerate colour models (for example a single colour): keep the colour segmentation.
      gc.setTo(cv::GC_BGD);
      gc.setTo(cv::GC_FGD, tree);
    }
    cv::Mat refined = (gc == cv::GC_FGD) | (gc == cv::GC_PR_FGD);
    cv::morphologyEx(refined, refined, cv::MORPH_CLOSE, join);
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x)
        if (y >= ground[static_cast<std::size_t>(x)]) refined.at<std::uint8_t>(y, x) = 0;
    auto [t2, h2] = pick(refined, nullptr);
    if (cv::countNonZero(t2) >= tree_area / 2 && h2 >= tree_h * 3 / 4) tree = t2;
  }

  cv::Mat up;
  if (s < 1.0) {
    cv::resize(tree, up, full.size(), 0, 0, cv::INTER_LINEAR);
    cv::threshold(up, up, 127, 255, cv::THRESH_BINARY);
  } else {
    up = tree;
  }
  return from_mat(up);
}

MaskResult extract_mask(const std::string& path, const MaskOptions& options, Report* report) {
  MaskResult r;
  LoadedImage img;
  {
    std::optional<Report::Stage> st;
    if (report) st.emplace(*report, "load");
    img = load_image(path);
  }
  std::optional<Report::Stage> st;
  if (report) st.emplace(*report, "mask");
  double strength = 0.0;
  if (img.has_transparency && !options.force_mask) {
    r.mode = "alpha";
    r.raw = img.alpha;
  } else if (options.force_mask || img.looks_like_mask || looks_like_soft_mask(img.rgb)) {
    r.mode = "mask";
    r.raw = Mask(img.rgb.width, img.rgb.height);
    for (std::size_t i = 0; i < r.raw.pixels.size(); ++i) {
      const int v = (img.rgb.pixels[3 * i] + img.rgb.pixels[3 * i + 1] + img.rgb.pixels[3 * i + 2]) / 3;
      r.raw.pixels[i] = v >= 128 ? 255 : 0;
    }
  } else {
    r.mode = "photo";
    r.from_photo = true;
    r.raw = segment_photo(img.rgb, path, options, r.warnings);
    strength = 1.0;
  }
  st.reset();
  std::optional<Report::Stage> st2;
  if (report) st2.emplace(*report, "clean");
  r.mask = clean_mask(r.raw, strength, path, r.warnings, &r.components);
  return r;
}

}  // namespace treerecon
