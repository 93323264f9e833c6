// Tree silhouettes from photos and masks.
#include "treerecon/image/mask.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <optional>
#include <array>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "treerecon/core/error.h"

namespace treerecon {

namespace {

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
  int dropped = 0, dropped_area = 0;
  for (int i = 1; i < n; ++i) {
    if (i == best || !significant(i)) continue;
    ++dropped;
    dropped_area = std::max(dropped_area, stats.at<int>(i, cv::CC_STAT_AREA));
  }
  if (dropped > 0)
    warnings.push_back("kept the silhouette that reaches the ground (" + std::to_string(stats.at<int>(best, cv::CC_STAT_AREA)) +
                       " px); dropped " + std::to_string(dropped) + " separate blob(s), the largest " +
                       std::to_string(dropped_area) + " px");
  Mask out(mask.width, mask.height);
  for (int y = 0; y < labels.rows; ++y) {
    const int* row = labels.ptr<int>(y);
    for (int x = 0; x < labels.cols; ++x) out.set(x, y, row[x] == best);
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
    cv::morphologyEx(m, m, cv::MORPH_OPEN, ellipse(3));
    cv::morphologyEx(m, m, cv::MORPH_CLOSE, ellipse(3));
    cv::medianBlur(m, m, 3);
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
  } else if (options.force_mask || img.looks_like_mask) {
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
