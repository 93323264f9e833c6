#pragma once
// Private to the image module: Mask <-> OpenCV conversions and kernel sizes shared by the mask
// cleaning, the photo segmentation and GrabCut.
#include <algorithm>
#include <cmath>

#include <opencv2/core.hpp>

#include "treerecon/image/image.h"

namespace treerecon::detail {

// A copy of the mask as an 8-bit single-channel matrix (0 / 255).
inline cv::Mat mask_to_mat(const Mask& m) {
  return cv::Mat(m.height, m.width, CV_8UC1, const_cast<std::uint8_t*>(m.pixels.data())).clone();
}

// Any non-zero pixel is tree.
inline Mask mat_to_mask(const cv::Mat& m) {
  Mask out(m.cols, m.rows);
  for (int y = 0; y < m.rows; ++y) {
    const std::uint8_t* row = m.ptr<std::uint8_t>(y);
    for (int x = 0; x < m.cols; ++x) out.set(x, y, row[x] != 0);
  }
  return out;
}

// The odd kernel size nearest v (at least 1): OpenCV's median blur and symmetric kernels need one.
inline int odd_kernel(double v) {
  const int k = std::max(1, static_cast<int>(std::lround(v)));
  return k % 2 == 0 ? k + 1 : k;
}

// GrabCut seeds its colour models with k-means on OpenCV's thread-global RNG: reset it before every
// call so a mask depends on its input only, not on what ran before in the process.
inline constexpr std::uint64_t kGrabCutRngSeed = 0x7265636f6eULL;
inline void reset_grabcut_rng() { cv::theRNG().state = kGrabCutRngSeed; }

}  // namespace treerecon::detail
