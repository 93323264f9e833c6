// GrabCut from a box or from a mask with strokes (Rother et al. 2004), on a downscaled copy.
#include "treerecon/image/grabcut.h"

#include <algorithm>
#include <charconv>
#include <cmath>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "image/cv_mask.h"
#include "treerecon/core/error.h"

namespace treerecon {

namespace {

constexpr int kMinBoxSide = 8;  // px: GrabCut needs some pixels of both classes

double work_scale(const RgbImage& photo, const GrabCutOptions& o) {
  return std::min(1.0, static_cast<double>(std::max(16, o.work_size)) / std::max(photo.width, photo.height));
}

cv::Mat small_photo(const RgbImage& photo, double s) {
  const cv::Mat full(photo.height, photo.width, CV_8UC3, const_cast<std::uint8_t*>(photo.pixels.data()));
  cv::Mat small;
  if (s < 1.0)
    cv::resize(full, small, cv::Size(std::max(1, static_cast<int>(std::lround(photo.width * s))),
                                     std::max(1, static_cast<int>(std::lround(photo.height * s)))),
               0, 0, cv::INTER_AREA);
  else
    small = full.clone();
  return small;
}

cv::Mat shrink_mask(const Mask& m, cv::Size size) {
  const cv::Mat full(m.height, m.width, CV_8UC1, const_cast<std::uint8_t*>(m.pixels.data()));
  cv::Mat out;
  if (full.size() == size) return full.clone();
  cv::resize(full, out, size, 0, 0, cv::INTER_AREA);
  return out;
}

// GrabCut on the trimap `gc` (cv::GC_* labels) within `roi`, then the result at full size.
Mask run(const RgbImage& photo, cv::Mat& img, cv::Mat& gc, cv::Rect roi, int iterations) {
  roi &= cv::Rect(0, 0, img.cols, img.rows);
  cv::Mat bgd, fgd;
  bool has_fg = false, has_bg = false;
  for (int y = roi.y; y < roi.y + roi.height; ++y)
    for (int x = roi.x; x < roi.x + roi.width; ++x) {
      const auto v = gc.at<std::uint8_t>(y, x);
      has_fg = has_fg || v == cv::GC_FGD || v == cv::GC_PR_FGD;
      has_bg = has_bg || v == cv::GC_BGD || v == cv::GC_PR_BGD;
    }
  if (has_fg && has_bg && roi.width >= 2 && roi.height >= 2) {
    try {
      cv::Mat sub = gc(roi);
      detail::reset_grabcut_rng();
      cv::grabCut(img(roi), sub, cv::Rect(), bgd, fgd, std::max(1, iterations), cv::GC_INIT_WITH_MASK);
    } catch (const cv::Exception&) {
      // Degenerate colour models (one colour only): keep the trimap's own decision.
    }
  }
  cv::Mat fg = (gc == cv::GC_FGD) | (gc == cv::GC_PR_FGD);
  cv::Mat up;
  if (fg.cols != photo.width || fg.rows != photo.height) {
    cv::resize(fg, up, cv::Size(photo.width, photo.height), 0, 0, cv::INTER_LINEAR);
    cv::threshold(up, up, 127, 255, cv::THRESH_BINARY);
  } else {
    up = fg;
  }
  return detail::mat_to_mask(up);
}

}  // namespace

Mask mask_from_box(const RgbImage& photo, const PixelBox& box, const std::string& source, const GrabCutOptions& options) {
  if (photo.empty()) throw InputError(source, "the photo is empty");
  const PixelBox b{std::max(0, box.x0), std::max(0, box.y0), std::min(photo.width, box.x1), std::min(photo.height, box.y1)};
  if (b.width() < kMinBoxSide || b.height() < kMinBoxSide)
    throw InputError(source, "the box " + std::to_string(box.x0) + "," + std::to_string(box.y0) + "," +
                                 std::to_string(box.x1) + "," + std::to_string(box.y1) + " covers less than " +
                                 std::to_string(kMinBoxSide) + " x " + std::to_string(kMinBoxSide) + " pixels of the " +
                                 std::to_string(photo.width) + " x " + std::to_string(photo.height) + " photo");
  const double s = work_scale(photo, options);
  cv::Mat img = small_photo(photo, s);
  cv::Rect r(static_cast<int>(std::floor(b.x0 * s)), static_cast<int>(std::floor(b.y0 * s)), 0, 0);
  r.width = std::max(2, static_cast<int>(std::ceil(b.x1 * s)) - r.x);
  r.height = std::max(2, static_cast<int>(std::ceil(b.y1 * s)) - r.y);
  r &= cv::Rect(0, 0, img.cols, img.rows);
  cv::Mat gc(img.size(), CV_8U, cv::Scalar(cv::GC_BGD));
  gc(r).setTo(cv::GC_PR_FGD);
  // The box's own border rows stay background for the colour model when the box does not touch the
  // frame (a tree cut by the frame keeps its border pixels as possible tree).
  // Run on the box grown by a margin so the background model sees what surrounds the tree.
  const int m = std::max(4, std::max(r.width, r.height) / 8);
  const cv::Rect roi(r.x - m, r.y - m, r.width + 2 * m, r.height + 2 * m);
  return run(photo, img, gc, roi, options.iterations);
}

Mask refine_mask(const RgbImage& photo, const Mask& current, const Mask& add, const Mask& remove, const std::string& source,
                 const GrabCutOptions& options) {
  if (photo.empty()) throw InputError(source, "the photo is empty");
  const auto check = [&](const Mask& m, const char* what) {
    if (!m.empty() && (m.width != photo.width || m.height != photo.height))
      throw InputError(source, std::string(what) + " is " + std::to_string(m.width) + " x " + std::to_string(m.height) +
                                   ", the photo " + std::to_string(photo.width) + " x " + std::to_string(photo.height));
  };
  check(current, "the mask");
  check(add, "the add strokes");
  check(remove, "the remove strokes");
  const double s = work_scale(photo, options);
  cv::Mat img = small_photo(photo, s);
  cv::Mat gc(img.size(), CV_8U, cv::Scalar(cv::GC_PR_BGD));
  if (!current.empty()) gc.setTo(cv::GC_PR_FGD, shrink_mask(current, img.size()) >= 128);
  // Strokes are thin: any coverage of a small pixel makes it sure.
  if (!add.empty()) gc.setTo(cv::GC_FGD, shrink_mask(add, img.size()) > 0);
  if (!remove.empty()) gc.setTo(cv::GC_BGD, shrink_mask(remove, img.size()) > 0);
  cv::Mat fg = (gc == cv::GC_FGD) | (gc == cv::GC_PR_FGD);
  if (cv::countNonZero(fg) == 0) return Mask(photo.width, photo.height);
  cv::Rect bb = cv::boundingRect(fg);
  const int m = std::max(4, std::max(bb.width, bb.height) / 8);
  // Far from the mask and the strokes is background for sure: GrabCut decides near the edges only.
  cv::Mat sure(img.size(), CV_8U, cv::Scalar(cv::GC_BGD));
  const cv::Rect roi = cv::Rect(bb.x - m, bb.y - m, bb.width + 2 * m, bb.height + 2 * m) & cv::Rect(0, 0, img.cols, img.rows);
  gc(roi).copyTo(sure(roi));
  return run(photo, img, sure, roi, options.iterations);
}

PixelBox parse_pixel_box(const std::string& text, const std::string& what) {
  int v[4];
  const char* p = text.data();
  const char* end = text.data() + text.size();
  for (int i = 0; i < 4; ++i) {
    while (p < end && *p == ' ') ++p;
    const auto r = std::from_chars(p, end, v[i]);
    if (r.ec != std::errc()) throw InputError(what, "expected X0,Y0,X1,Y1 in pixels, got '" + text + "'");
    p = r.ptr;
    while (p < end && *p == ' ') ++p;
    if (i < 3) {
      if (p >= end || *p != ',') throw InputError(what, "expected X0,Y0,X1,Y1 in pixels, got '" + text + "'");
      ++p;
    }
  }
  if (p != end) throw InputError(what, "expected X0,Y0,X1,Y1 in pixels, got '" + text + "'");
  PixelBox b{std::min(v[0], v[2]), std::min(v[1], v[3]), std::max(v[0], v[2]), std::max(v[1], v[3])};
  return b;
}

}  // namespace treerecon
