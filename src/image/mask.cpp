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

#include "image/cv_mask.h"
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

using detail::mask_to_mat;
using detail::mat_to_mask;
using detail::odd_kernel;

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
  cv::Mat m = mask_to_mat(mask);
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
  cv::Mat m = mask_to_mat(mask);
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
    cv::morphologyEx(m, m, cv::MORPH_CLOSE, ellipse(odd_kernel(std::max(3.0, 0.025 * h * strength))));
    cv::morphologyEx(m, m, cv::MORPH_OPEN, ellipse(odd_kernel(std::max(3.0, 0.006 * h * strength))));
    cv::medianBlur(m, m, std::min(9, odd_kernel(std::max(3.0, 0.008 * h * strength))));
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
  Mask cleaned = keep_grounded_component(mat_to_mask(m), std::max(2, static_cast<int>(0.02 * h)), warnings, components);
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
    PhotoSegmentation seg = segment_photo_scored(img.rgb, path, options, r.warnings);
    r.raw = std::move(seg.mask);
    r.confidence = seg.confidence;
    strength = 1.0;
  }
  st.reset();
  std::optional<Report::Stage> st2;
  if (report) st2.emplace(*report, "clean");
  r.mask = clean_mask(r.raw, strength, path, r.warnings, &r.components);
  return r;
}

}  // namespace treerecon
