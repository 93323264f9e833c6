// Automatic tree masks from ordinary photos: sky model, horizon, candidate trees, trunk below the
// horizon, GrabCut (Rother, Kolmogorov and Blake 2004), and a confidence for the result.
#include <algorithm>
#include <array>
#include <cmath>
#include <numeric>
#include <utility>

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "image/cv_mask.h"
#include "treerecon/core/error.h"
#include "treerecon/image/grabcut.h"
#include "treerecon/image/mask.h"

namespace treerecon {

namespace {

// All thresholds are in CIE Lab units (L in [0, 100]) at the working resolution.
constexpr int kTextureWindow = 5;           // px: window of the local standard deviation of L
constexpr float kSkySeedTexture = 2.0f;     // Lab std: skies and clouds are smooth, leaves and twigs are not
constexpr float kSkyTexture = 4.0f;         // L std: above this a pixel is never sky
constexpr double kMinSkySeedFrac = 0.002;   // of the photo: smaller smooth patches are not sky seeds
constexpr double kNoSkyFrac = 0.03;         // of the photo: less sky seed than this -> no usable sky
constexpr int kSkyClusters = 4;             // blue, cloud, haze, glow: a sky is several colours
constexpr int kSkySamples = 6000;           // pixels of the sky seeds used for the clusters
constexpr float kSkyDistance = 3.0f;        // Mahalanobis distance to the nearest sky cluster
constexpr float kSkySureDistance = 1.5f;    // ... below this (and smooth) the pixel is sky for sure
constexpr float kTreeSureDistance = 6.0f;   // ... above this a candidate pixel is tree for sure
constexpr std::array<float, 3> kSkySigmaFloor = {1.5f, 1.0f, 1.0f};
constexpr double kHorizonSlope = 0.08;      // rows per column the hidden ground line may rise
constexpr float kCloudMinL = 70.0f;         // bright, grey and smooth pixels joined to the sky are clouds
constexpr float kCloudChroma = 10.0f;       // |a|: neither green nor red
constexpr float kCloudYellow = 8.0f;        // b: white or bluish, not yellow
constexpr double kJoinFrac = 0.02;          // of the height: closing that joins twigs into one crown
constexpr double kMinCandidateFrac = 0.003; // of the photo: smaller components are not trees
constexpr double kMinCandidateHeight = 1.0 / 12.0;  // of the photo height
constexpr double kRivalAreaFrac = 0.2;      // candidates smaller than this share of the largest are not picked
constexpr double kLowColumnFrac = 0.3;      // columns whose object rises less than this share of the tree
                                            // height above the horizon are a forest line, hedge or fence
constexpr double kForestMaxFrac = 0.5;      // a side object lower than this share of the tree is a forest line
constexpr double kForestSolid = 0.8;        // share of its rows a forest line fills at the photo's edge
constexpr double kForestMargin = 0.05;      // of the tree height: the crown rises this much above it
constexpr double kTrunkSearchFrac = 0.15;   // lowest share of the tree where the trunk column is sought
constexpr double kCrownUpperFrac = 0.6;     // of the tree height: the rows whose centroid the trunk stands under
constexpr double kTrunkOffCentre = 0.05;    // counted rows per column of distance from that centroid
constexpr double kMaxTrunkWidthFrac = 0.1;  // of the tree height: the widest trunk
constexpr double kTrunkGapFrac = 0.04;      // of the height: this many rows like their flanks end the trunk
constexpr double kTrunkContrast = 8.0;      // Lab distance of the trunk strip from its flanks
constexpr double kTrunkLeanCost = 0.5;      // Lab units per pixel of offset from the previous row
constexpr double kRoiMarginFrac = 0.125;    // of the tree box: margin GrabCut sees around the tree
constexpr double kProfileRadiusFrac = 1.0 / 150;  // of the width: running maximum of the height profile
constexpr double kValleyRiseFrac = 0.15;    // of the peak height: a rise this large after a valley is another tree
constexpr double kMinSplitWidthFrac = 0.3;  // of the component's width: the narrowest tree split off it
constexpr double kMinPocketFrac = 0.001;    // of the photo: sky-coloured patches cut off from the sky (seen through
                                            // a gap between crowns) at least this large are background
constexpr double kMaxHoleFrac = 0.05;       // of the mask's area: enclosed holes up to this size are filled (sky
                                            // seen through the crown: the mask is the crown's envelope)
constexpr double kAgreementFloor = 0.3;     // GrabCut / candidate IoU at which the confidence is 0
constexpr double kFrameSideFactor = 0.9;    // confidence factor per side of the frame the mask touches (not the bottom)
constexpr int kGrabCutSize = 200;           // px: longer side of the region GrabCut runs on (its graph cut is the slow part)

using detail::mat_to_mask;
using detail::odd_kernel;

// Deterministic k-means (Lloyd) on Lab samples, seeded at evenly spaced L quantiles.
struct Cluster {
  cv::Vec3f mean, sigma;
};

std::vector<Cluster> cluster_sky(const std::vector<cv::Vec3f>& samples, int k) {
  std::vector<cv::Vec3f> sorted = samples;
  std::sort(sorted.begin(), sorted.end(), [](const cv::Vec3f& a, const cv::Vec3f& b) { return a[0] < b[0]; });
  std::vector<cv::Vec3f> centres(static_cast<std::size_t>(k));
  for (int i = 0; i < k; ++i) centres[static_cast<std::size_t>(i)] = sorted[(sorted.size() * (2 * i + 1)) / (2 * k)];
  std::vector<int> label(samples.size(), 0);
  for (int it = 0; it < 10; ++it) {
    for (std::size_t s = 0; s < samples.size(); ++s) {
      float best = 1e30f;
      for (int i = 0; i < k; ++i) {
        const cv::Vec3f d = samples[s] - centres[static_cast<std::size_t>(i)];
        const float d2 = d.dot(d);
        if (d2 < best) best = d2, label[s] = i;
      }
    }
    std::vector<cv::Vec3d> sum(static_cast<std::size_t>(k), cv::Vec3d(0, 0, 0));
    std::vector<int> n(static_cast<std::size_t>(k), 0);
    for (std::size_t s = 0; s < samples.size(); ++s) {
      sum[static_cast<std::size_t>(label[s])] += cv::Vec3d(samples[s]);
      ++n[static_cast<std::size_t>(label[s])];
    }
    for (int i = 0; i < k; ++i)
      if (n[static_cast<std::size_t>(i)] > 0) centres[static_cast<std::size_t>(i)] = cv::Vec3f(sum[static_cast<std::size_t>(i)] / n[static_cast<std::size_t>(i)]);
  }
  std::vector<Cluster> out;
  for (int i = 0; i < k; ++i) {
    cv::Vec3d var(0, 0, 0);
    int n = 0;
    for (std::size_t s = 0; s < samples.size(); ++s)
      if (label[s] == i) {
        const cv::Vec3f d = samples[s] - centres[static_cast<std::size_t>(i)];
        var += cv::Vec3d(d[0] * d[0], d[1] * d[1], d[2] * d[2]);
        ++n;
      }
    if (n < 10) continue;
    Cluster c;
    c.mean = centres[static_cast<std::size_t>(i)];
    for (int ch = 0; ch < 3; ++ch) c.sigma[ch] = std::max(kSkySigmaFloor[static_cast<std::size_t>(ch)], static_cast<float>(std::sqrt(var[ch] / n)));
    out.push_back(c);
  }
  return out;
}

std::string no_sky_error() {
  return "no tree found: no smooth sky along the top or sides of the photo to separate the tree from; "
         "give --box X0,Y0,X1,Y1 around the tree, or draw a mask in `treerecon view PHOTO`";
}

float median_of(std::vector<float>& v) {
  if (v.empty()) return 0.0f;
  const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}

}  // namespace

PhotoSegmentation segment_photo_scored(const RgbImage& photo, const std::string& source, const MaskOptions& options,
                                       std::vector<std::string>& warnings) {
  if (photo.width < 16 || photo.height < 16)
    throw InputError(source, "the photo is too small (" + std::to_string(photo.width) + "x" + std::to_string(photo.height) +
                                 "); need at least 16x16 pixels");
  PhotoSegmentation result;
  if (options.box) {
    // The user's box: GrabCut inside it, nothing automatic to judge.
    result.mask = mask_from_box(photo, *options.box, source);
    result.confidence = 1.0;
    result.candidates = 1;
    return result;
  }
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
  const double area = static_cast<double>(W) * H;
  cv::Mat lab;
  small.convertTo(lab, CV_32FC3, 1.0 / 255.0);
  cv::cvtColor(lab, lab, cv::COLOR_RGB2Lab);

  // --- Texture: local standard deviation of the Lab colour. Sky and clouds are smooth; leaves, bark and twigs
  // are not. This is what separates a grey crown from a grey sky when hue does not.
  // `tex` on L; `tex_lab` on all three channels, for the sky seeds: a sky and a ground of the same
  // lightness still differ in hue at the horizon, so the seeds do not run into the ground.
  cv::Mat var(H, W, CV_32F, cv::Scalar(0)), tex, tex_lab;
  for (int c = 0; c < 3; ++c) {
    cv::Mat ch, mean, mean2;
    cv::extractChannel(lab, ch, c);
    cv::boxFilter(ch, mean, CV_32F, cv::Size(kTextureWindow, kTextureWindow));
    cv::boxFilter(ch.mul(ch), mean2, CV_32F, cv::Size(kTextureWindow, kTextureWindow));
    const cv::Mat v = cv::max(mean2 - mean.mul(mean), 0.0);
    if (c == 0) cv::sqrt(v, tex);
    var += v;
  }
  cv::sqrt(var, tex_lab);

  // --- Sky seeds: smooth regions touching the top edge, or a side edge in the upper half (a crown
  // cut by the top of the frame still has sky beside it).
  cv::Mat smooth = tex_lab < kSkySeedTexture;
  cv::Mat labels, stats, centroids;
  int n = cv::connectedComponentsWithStats(smooth, labels, stats, centroids, 4, CV_32S);
  std::vector<char> seed_label(static_cast<std::size_t>(n), 0);
  for (int x = 0; x < W; ++x) seed_label[static_cast<std::size_t>(labels.at<int>(0, x))] = 1;
  for (int y = 0; y < H / 2; ++y) {
    seed_label[static_cast<std::size_t>(labels.at<int>(y, 0))] = 1;
    seed_label[static_cast<std::size_t>(labels.at<int>(y, W - 1))] = 1;
  }
  seed_label[0] = 0;
  std::size_t seed_count = 0;
  for (int i = 1; i < n; ++i) {
    if (stats.at<int>(i, cv::CC_STAT_AREA) < kMinSkySeedFrac * area) seed_label[static_cast<std::size_t>(i)] = 0;
    if (seed_label[static_cast<std::size_t>(i)]) seed_count += static_cast<std::size_t>(stats.at<int>(i, cv::CC_STAT_AREA));
  }
  // Label 0 is the textured background of connectedComponents: never a seed.
  if (seed_count < kNoSkyFrac * area) throw InputError(source, no_sky_error());
  cv::Mat seeds(H, W, CV_8U, cv::Scalar(0));
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x)
      if (smooth.at<std::uint8_t>(y, x) && seed_label[static_cast<std::size_t>(labels.at<int>(y, x))]) seeds.at<std::uint8_t>(y, x) = 255;

  // --- Sky colour model: clusters of the seeds' Lab colours (a sky is blue, cloud, haze and glow).
  std::vector<cv::Vec3f> samples;
  const std::size_t stride = std::max<std::size_t>(1, seed_count / kSkySamples);
  std::size_t seen = 0;
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x)
      if (seeds.at<std::uint8_t>(y, x) && (seen++ % stride) == 0) samples.push_back(lab.at<cv::Vec3f>(y, x));
  const std::vector<Cluster> sky_model = cluster_sky(samples, kSkyClusters);
  cv::Mat dist(H, W, CV_32F);
  for (int y = 0; y < H; ++y) {
    const cv::Vec3f* p = lab.ptr<cv::Vec3f>(y);
    float* d = dist.ptr<float>(y);
    for (int x = 0; x < W; ++x) {
      float best = 1e30f;
      for (const auto& c : sky_model) {
        const float a = (p[x][0] - c.mean[0]) / c.sigma[0], b = (p[x][1] - c.mean[1]) / c.sigma[1],
                    e = (p[x][2] - c.mean[2]) / c.sigma[2];
        best = std::min(best, a * a + b * b + e * e);
      }
      d[x] = std::sqrt(best);
    }
  }
  cv::Mat skylike = ((dist < kSkyDistance) & (tex < kSkyTexture)) | seeds;
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const cv::Vec3f& p = lab.at<cv::Vec3f>(y, x);
      if (p[0] > kCloudMinL && std::abs(p[1]) < kCloudChroma && p[2] < kCloudYellow && tex.at<float>(y, x) < kSkyTexture)
        skylike.at<std::uint8_t>(y, x) = 255;
    }
  // The sky is what of it connects to the seeds; sky-coloured roofs, water and snow below it do
  // not define the horizon.
  cv::Mat sky(H, W, CV_8U, cv::Scalar(0));
  {
    n = cv::connectedComponents(skylike, labels, 8, CV_32S);
    std::vector<char> keep(static_cast<std::size_t>(n), 0);
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x)
        if (seeds.at<std::uint8_t>(y, x)) keep[static_cast<std::size_t>(labels.at<int>(y, x))] = 1;
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x)
        if (keep[static_cast<std::size_t>(labels.at<int>(y, x))] && skylike.at<std::uint8_t>(y, x)) sky.at<std::uint8_t>(y, x) = 255;
  }

  // Sky seen through gaps between crowns is cut off from the seeds: sky-coloured or cloud-like
  // patches of some size are background too (they do not move the horizon: a white wall could be one).
  cv::Mat pocket_labels, pst, pc;
  const int n_pockets = cv::connectedComponentsWithStats(skylike & ~sky, pocket_labels, pst, pc, 8, CV_32S);
  std::vector<char> pocket_ok(static_cast<std::size_t>(n_pockets), 0);
  {
    // Sky colour, not only cloud-like white: the sun's glare inside a backlit crown stays tree.
    std::vector<int> blue(static_cast<std::size_t>(n_pockets), 0);
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x)
        if (pocket_labels.at<int>(y, x) > 0 && dist.at<float>(y, x) < kSkyDistance) ++blue[static_cast<std::size_t>(pocket_labels.at<int>(y, x))];
    for (int i = 1; i < n_pockets; ++i)
      pocket_ok[static_cast<std::size_t>(i)] = pst.at<int>(i, cv::CC_STAT_AREA) >= kMinPocketFrac * area &&
                                               2 * blue[static_cast<std::size_t>(i)] >= pst.at<int>(i, cv::CC_STAT_AREA);
  }

  // --- Horizon: the deepest sky reach anywhere, rising at most kHorizonSlope per column away from
  // it, and never above a column's own lowest sky (a crown or a cloud bank hides the horizon, it
  // does not raise it).
  std::vector<int> horizon(static_cast<std::size_t>(W), 0), ground(static_cast<std::size_t>(W), H);
  {
    std::vector<int> low(static_cast<std::size_t>(W), -1);
    for (int x = 0; x < W; ++x)
      for (int y = H - 1; y >= 0; --y)
        if (sky.at<std::uint8_t>(y, x)) {
          low[static_cast<std::size_t>(x)] = y;
          break;
        }
    for (int x = 0; x < W; ++x) {
      double g = -1;
      for (int x2 = 0; x2 < W; ++x2)
        if (low[static_cast<std::size_t>(x2)] >= 0) g = std::max(g, low[static_cast<std::size_t>(x2)] - kHorizonSlope * std::abs(x - x2));
      const int own = low[static_cast<std::size_t>(x)] + 1;
      ground[static_cast<std::size_t>(x)] = std::clamp(std::max(own, static_cast<int>(std::lround(g)) + 1), 0, H);
      horizon[static_cast<std::size_t>(x)] = ground[static_cast<std::size_t>(x)];
    }
  }

  // --- Candidate trees: not sky, above the horizon, twigs joined into crowns.
  cv::Mat above(H, W, CV_8U, cv::Scalar(0));
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x)
      if (!sky.at<std::uint8_t>(y, x) && y < horizon[static_cast<std::size_t>(x)]) above.at<std::uint8_t>(y, x) = 255;
  const auto join = cv::getStructuringElement(cv::MORPH_ELLIPSE, cv::Size(odd_kernel(kJoinFrac * H), odd_kernel(kJoinFrac * H)));
  cv::Mat joined;
  cv::morphologyEx(above, joined, cv::MORPH_CLOSE, join);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x)
      if (y >= horizon[static_cast<std::size_t>(x)]) joined.at<std::uint8_t>(y, x) = 0;
  n = cv::connectedComponentsWithStats(joined, labels, stats, centroids, 8, CV_32S);
  std::vector<int> cands;
  int largest = 0;
  for (int i = 1; i < n; ++i) {
    if (stats.at<int>(i, cv::CC_STAT_AREA) < kMinCandidateFrac * area || stats.at<int>(i, cv::CC_STAT_HEIGHT) < kMinCandidateHeight * H) continue;
    cands.push_back(i);
    largest = std::max(largest, stats.at<int>(i, cv::CC_STAT_AREA));
  }
  if (cands.empty())
    throw InputError(source, "no tree found: nothing large enough stands out against the sky; give --box X0,Y0,X1,Y1 around "
                             "the tree or --pick X,Y on it, or draw a mask in `treerecon view PHOTO`");
  int chosen = -1;
  int rivals = 0;
  if (options.pick) {
    const double px = (*options.pick)[0] * s, py = (*options.pick)[1] * s;
    if (px < 0 || py < 0 || px >= W || py >= H)
      throw InputError(source, "--pick " + std::to_string((*options.pick)[0]) + "," + std::to_string((*options.pick)[1]) +
                                   " is outside the " + std::to_string(photo.width) + " x " + std::to_string(photo.height) + " photo");
    const int at = labels.at<int>(static_cast<int>(py), static_cast<int>(px));
    if (at > 0 && std::find(cands.begin(), cands.end(), at) != cands.end()) {
      chosen = at;
    } else {
      // Nearest candidate pixel to the pick.
      double best = 1e30;
      for (int y = 0; y < H; ++y)
        for (int x = 0; x < W; ++x) {
          const int l = labels.at<int>(y, x);
          if (l <= 0 || std::find(cands.begin(), cands.end(), l) == cands.end()) continue;
          const double d = std::hypot(x - px, y - py);
          if (d < best) best = d, chosen = l;
        }
    }
  } else {
    // The tree nearest the centre among those of comparable size.
    double best = 1e30;
    for (int i : cands) {
      if (stats.at<int>(i, cv::CC_STAT_AREA) < kRivalAreaFrac * largest) continue;
      ++rivals;
      const double d = std::hypot(centroids.at<double>(i, 0) - 0.5 * W, centroids.at<double>(i, 1) - 0.5 * H);
      if (d < best || (d == best && stats.at<int>(i, cv::CC_STAT_AREA) > stats.at<int>(chosen, cv::CC_STAT_AREA))) best = d, chosen = i;
    }
  }
  result.candidates = static_cast<int>(cands.size());
  cv::Mat tree = labels == chosen;
  cv::Mat rival(H, W, CV_8U, cv::Scalar(0));
  for (int i : cands)
    if (i != chosen) rival.setTo(255, labels == i);
  // --- Neighbouring crowns joined into one component: the height profile of the component (its
  // top above the horizon, per column) has a peak per tree. From the peak nearest the pick (or the
  // component's centroid) the tree extends outwards while the profile keeps falling; where it
  // rises again by more than kValleyRiseFrac of the tree height, the valley before the rise is
  // the boundary with the next tree.
  {
    const cv::Rect b0 = cv::boundingRect(tree);
    std::vector<double> hgt(static_cast<std::size_t>(W), 0);
    for (int x = b0.x; x < b0.x + b0.width; ++x)
      for (int y = b0.y; y < b0.y + b0.height; ++y)
        if (tree.at<std::uint8_t>(y, x)) {
          hgt[static_cast<std::size_t>(x)] = horizon[static_cast<std::size_t>(x)] - y;
          break;
        }
    // A running maximum over a few columns: leafless crowns are ragged. It stays narrower than
    // the notch between two crowns that touch low down, or the valley is filled in.
    const int r = std::max(1, static_cast<int>(kProfileRadiusFrac * W));
    std::vector<double> prof(static_cast<std::size_t>(W), 0);
    for (int x = b0.x; x < b0.x + b0.width; ++x)
      for (int k = std::max(b0.x, x - r); k <= std::min(b0.x + b0.width - 1, x + r); ++k)
        prof[static_cast<std::size_t>(x)] = std::max(prof[static_cast<std::size_t>(x)], hgt[static_cast<std::size_t>(k)]);
    int start = static_cast<int>(centroids.at<double>(chosen, 0));
    if (options.pick) start = static_cast<int>((*options.pick)[0] * s);
    start = std::clamp(start, b0.x, b0.x + b0.width - 1);
    for (bool moved = true; moved;) {  // climb to the peak
      moved = false;
      for (int d : {-1, 1}) {
        const int x = start + d;
        if (x >= b0.x && x < b0.x + b0.width && prof[static_cast<std::size_t>(x)] > prof[static_cast<std::size_t>(start)]) {
          start = x;
          moved = true;
          break;
        }
      }
    }
    const double rise = kValleyRiseFrac * prof[static_cast<std::size_t>(start)];
    const auto walk = [&](int d) {
      int x = start, valley = start;
      for (; x + d >= b0.x && x + d < b0.x + b0.width; x += d) {
        const double h = prof[static_cast<std::size_t>(x + d)];
        if (h < prof[static_cast<std::size_t>(valley)]) valley = x + d;
        if (h > prof[static_cast<std::size_t>(valley)] + rise) return valley;
      }
      return x;
    };
    const int xl = walk(-1), xr = walk(1);
    // A narrow slice is a notch in one ragged crown, not a tree of its own.
    if ((xl > b0.x || xr < b0.x + b0.width - 1) && xr - xl + 1 >= kMinSplitWidthFrac * b0.width) {
      cv::Mat other = tree.clone();
      other.colRange(xl, xr + 1).setTo(0);
      rival |= other;
      tree.colRange(b0.x, xl).setTo(0);
      tree.colRange(xr + 1, b0.x + b0.width).setTo(0);
      ++rivals;
      if (!options.pick) warnings.push_back("the tree's crown touches another; took the one nearest the centre (--pick X,Y chooses another)");
    }
  }
  cv::Mat tree_raw = tree & above;
  const cv::Rect tb = cv::boundingRect(tree);
  const int tree_bottom = tb.y + tb.height - 1;
  const int tree_h = tb.height;

  // --- Crown columns: the contiguous run of columns where the object rises well above the
  // horizon. Beyond it the candidate is a forest line, hedge, fence or building joined to the
  // crown: left for GrabCut as probable background.
  std::vector<int> top(static_cast<std::size_t>(W), H);
  for (int x = tb.x; x < tb.x + tb.width; ++x)
    for (int y = tb.y; y <= tree_bottom; ++y)
      if (tree.at<std::uint8_t>(y, x)) {
        top[static_cast<std::size_t>(x)] = y;
        break;
      }
  // Where the candidate runs off a side of the photo below the crown, it is a forest line or a
  // hedge joined to the tree: its top at the edge is the level the crown must rise above there.
  const auto side_level = [&](bool left) {
    const int band = std::max(3, W / 30);
    if (left ? tb.x > 0 : tb.x + tb.width < W) return -1;
    std::vector<int> v;
    for (int i = 0; i < band; ++i) v.push_back(top[static_cast<std::size_t>(left ? i : W - 1 - i)]);
    std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2), v.end());
    const int level = v[v.size() / 2];
    const int x = left ? 0 : W - 1;
    if (level >= H || horizon[static_cast<std::size_t>(x)] - level >= kForestMaxFrac * tree_h) return -1;
    // It stands on the ground: solid from its top down to the horizon (twigs of a crown cut by the
    // frame have sky below them).
    int solid = 0, rows = 0;
    for (int i = 0; i < band; ++i) {
      const int xi = left ? i : W - 1 - i;
      for (int y = level; y < horizon[static_cast<std::size_t>(xi)]; ++y, ++rows) solid += tree.at<std::uint8_t>(y, xi) ? 1 : 0;
    }
    return rows > 0 && solid >= kForestSolid * rows ? level : -1;
  };
  const int forest_left = side_level(true), forest_right = side_level(false);
  int trunk_x = tb.x + tb.width / 2, trunk_w = 2;
  const auto forest_at = [&](int x) { return x < trunk_x ? forest_left : forest_right; };
  const auto tall = [&](int x) {
    if (horizon[static_cast<std::size_t>(x)] - top[static_cast<std::size_t>(x)] < kLowColumnFrac * tree_h) return false;
    const int f = forest_at(x);
    return f < 0 || top[static_cast<std::size_t>(x)] < f - kForestMargin * tree_h;
  };

  // --- Trunk column: in the lowest part of the tree, the column with the most tree pixels
  // (vertical continuity), then its width on the lowest row.
  {
    // Rows counted per column up from the horizon there (it may slope).
    const int band = std::max(2, static_cast<int>(kTrunkSearchFrac * tree_h));
    std::vector<int> count(static_cast<std::size_t>(W), 0);
    for (int x = tb.x; x < tb.x + tb.width; ++x) {
      const int hb = std::min(horizon[static_cast<std::size_t>(x)], H) - 1;
      for (int y = std::max(0, hb - band); y <= hb; ++y)
        if (tree_raw.at<std::uint8_t>(y, x)) ++count[static_cast<std::size_t>(x)];
    }
    // A tree stands under its crown: the search is centred on the crown's centroid (its upper
    // rows, clear of hedges and forest lines), and among equal counts the nearest column wins.
    double ux = 0, un = 0;
    const int upper = tb.y + static_cast<int>(kCrownUpperFrac * tree_h);
    for (int y = tb.y; y < upper; ++y)
      for (int x = tb.x; x < tb.x + tb.width; ++x)
        if (tree_raw.at<std::uint8_t>(y, x)) ux += x, un += 1;
    const int cx = un > 0 ? static_cast<int>(ux / un) : tb.x + tb.width / 2;
    double best = -1e30;
    for (int x = std::max(tb.x + 1, cx - tb.width / 4); x + 1 < tb.x + tb.width && x <= cx + tb.width / 4; ++x) {
      const int c = count[static_cast<std::size_t>(x - 1)] + count[static_cast<std::size_t>(x)] + count[static_cast<std::size_t>(x + 1)];
      const double score = c - kTrunkOffCentre * std::abs(x - cx);
      if (score > best) best = score, trunk_x = x;
    }
    int yb = std::min(horizon[static_cast<std::size_t>(trunk_x)], H) - 1;
    while (yb > tb.y && !tree_raw.at<std::uint8_t>(yb, trunk_x)) --yb;
    int l = trunk_x, r = trunk_x;
    while (l > 0 && tree_raw.at<std::uint8_t>(yb, l - 1)) --l;
    while (r + 1 < W && tree_raw.at<std::uint8_t>(yb, r + 1)) ++r;
    trunk_w = std::clamp(r - l + 1, 2, std::max(2, static_cast<int>(kMaxTrunkWidthFrac * tree_h)));
  }
  int crown_x0 = trunk_x, crown_x1 = trunk_x;
  {
    int x = std::clamp(trunk_x, tb.x, tb.x + tb.width - 1);
    // Start from the tallest column next to the trunk if the trunk column itself is low.
    crown_x0 = crown_x1 = x;
    while (crown_x0 > tb.x && (tall(crown_x0 - 1) || crown_x0 - 1 >= trunk_x - trunk_w)) --crown_x0;
    while (crown_x1 + 1 < tb.x + tb.width && (tall(crown_x1 + 1) || crown_x1 + 1 <= trunk_x + trunk_w)) ++crown_x1;
  }

  // --- GrabCut trimap. Sure sky and the ground outside the trunk strip are background; the
  // candidate's clearly-not-sky pixels in the crown columns are tree; the trunk strip below the
  // horizon, down to the bottom of the photo, is probably tree and GrabCut decides where it ends.
  const int mx = std::max(4, static_cast<int>(kRoiMarginFrac * tb.width)), my = std::max(4, static_cast<int>(kRoiMarginFrac * tb.height));
  const cv::Rect roi = cv::Rect(tb.x - mx, tb.y - my, tb.width + 2 * mx, H) & cv::Rect(0, 0, W, H);
  const int strip_half = std::max(1, trunk_w / 2), margin_half = std::max(3, trunk_w * 3 / 2);
  // Where the trunk meets the ground: going down the strip from the horizon, the trunk is a
  // vertical object whose colour differs from what lies beside it on both sides; where the strip
  // looks like its flanks for 4 % of the height, it is the ground (a roof line, a fence rail
  // or a shadow band crossing the trunk is thinner). A forest line, a fence or a wall
  // behind the trunk is beside it too, so the trunk no longer stops there.
  int trunk_end = H;
  std::vector<int> trunk_centre(static_cast<std::size_t>(H), trunk_x);
  {
    const int gap = std::max(2, static_cast<int>(kTrunkGapFrac * H));
    const int core = std::max(0, strip_half / 2), flank = std::max(2, strip_half);
    std::array<std::vector<float>, 3> v;
    const auto median_colour = [&](int y, int x0, int x1) {
      for (auto& e : v) e.clear();
      for (int x = std::max(0, x0); x <= std::min(W - 1, x1); ++x)
        for (int c = 0; c < 3; ++c) v[static_cast<std::size_t>(c)].push_back(lab.at<cv::Vec3f>(y, x)[c]);
      cv::Vec3f m(0, 0, 0);
      if (!v[0].empty())
        for (int c = 0; c < 3; ++c) m[c] = median_of(v[static_cast<std::size_t>(c)]);
      return std::make_pair(m, !v[0].empty());
    };
    // The trunk is tracked row by row (it may lean or be located a pixel off): each row takes the
    // offset within half a trunk width of the previous row's centre with the most contrast.
    int run = 0, centre = trunk_x;
    for (int y = std::min(horizon[static_cast<std::size_t>(trunk_x)], H); y < H; ++y) {
      double contrast = -1;
      int best_c = centre;
      for (int o = -strip_half; o <= strip_half; ++o) {
        const int xc = centre + o;
        if (xc < 0 || xc >= W) continue;
        const auto [c, ok] = median_colour(y, xc - core, xc + core);
        const auto [l, okl] = median_colour(y, xc - strip_half - flank, xc - strip_half - 1);
        const auto [r, okr] = median_colour(y, xc + strip_half + 1, xc + strip_half + flank);
        if (!ok) continue;
        double k = 1e9;
        if (okl) k = std::min(k, static_cast<double>(cv::norm(c - l)));
        if (okr) k = std::min(k, static_cast<double>(cv::norm(c - r)));
        // Ties keep the straight line.
        k -= kTrunkLeanCost * std::abs(o);
        if (k > contrast) contrast = k, best_c = xc;
      }
      trunk_centre[static_cast<std::size_t>(y)] = best_c;
      if (contrast < kTrunkContrast) {
        if (++run >= gap) {
          trunk_end = y - run + 1;
          break;
        }
      } else {
        run = 0;
        centre = best_c;
      }
    }
  }
  // A pocket inside the crown is sky seen through it (the mask is the crown's envelope); one that
  // also borders the frame or something that is not this tree lies between it and a neighbour.
  cv::Mat pocket(H, W, CV_8U, cv::Scalar(0));
  {
    std::vector<char> open(static_cast<std::size_t>(n_pockets), 0);
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x) {
        const int l = pocket_labels.at<int>(y, x);
        if (l <= 0 || !pocket_ok[static_cast<std::size_t>(l)] || open[static_cast<std::size_t>(l)]) continue;
        for (const auto [dx, dy] : {std::pair{-1, 0}, std::pair{1, 0}, std::pair{0, -1}, std::pair{0, 1}}) {
          const int xn = x + dx, yn = y + dy;
          if (xn < 0 || yn < 0 || xn >= W || yn >= H || (pocket_labels.at<int>(yn, xn) != l && !tree.at<std::uint8_t>(yn, xn)))
            open[static_cast<std::size_t>(l)] = 1;
        }
      }
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x)
        if (open[static_cast<std::size_t>(pocket_labels.at<int>(y, x))]) pocket.at<std::uint8_t>(y, x) = 255;
  }
  cv::Mat gc(H, W, CV_8U, cv::Scalar(cv::GC_BGD));
  cv::Mat before(H, W, CV_8U, cv::Scalar(0));
  for (int y = roi.y; y < roi.y + roi.height; ++y)
    for (int x = roi.x; x < roi.x + roi.width; ++x) {
      const float d = dist.at<float>(y, x);
      const bool below = y >= horizon[static_cast<std::size_t>(x)] || y > tree_bottom;
      const bool in_crown = x >= crown_x0 && x <= crown_x1;
      const int dx = std::abs(x - (below ? trunk_centre[static_cast<std::size_t>(y)] : trunk_x));
      std::uint8_t v = cv::GC_PR_BGD;
      if (below) {
        if (y >= trunk_end) v = dx <= margin_half ? cv::GC_PR_BGD : cv::GC_BGD;
        else if (dx <= strip_half / 2) v = cv::GC_FGD;
        else if (dx <= strip_half) v = cv::GC_PR_FGD;
        else if (dx <= margin_half) v = cv::GC_PR_BGD;
        else v = cv::GC_BGD;
      } else if (pocket.at<std::uint8_t>(y, x)) {
        v = cv::GC_BGD;
      } else if (tree.at<std::uint8_t>(y, x)) {
        const int f = forest_at(x);
        if (!in_crown) v = f >= 0 ? cv::GC_BGD : cv::GC_PR_BGD;
        else if (f >= 0 && y > f) v = dx <= margin_half ? cv::GC_PR_FGD : cv::GC_PR_BGD;  // the forest line under the crown
        else if (tree_raw.at<std::uint8_t>(y, x) && d > kTreeSureDistance) v = cv::GC_FGD;
        else v = cv::GC_PR_FGD;
      } else if (rival.at<std::uint8_t>(y, x)) {
        v = cv::GC_BGD;  // another candidate: another tree or object
      } else if (sky.at<std::uint8_t>(y, x)) {
        v = cv::GC_BGD;
      }
      gc.at<std::uint8_t>(y, x) = v;
      if (v == cv::GC_FGD || v == cv::GC_PR_FGD) before.at<std::uint8_t>(y, x) = 255;
    }
  if (options.grabcut_iterations > 0 && cv::countNonZero(gc == cv::GC_FGD) > 0) {
    // GrabCut's graph cut dominates the time: it runs at half the working size at most, and its
    // decision on the probable pixels is scaled back (the sure ones stay as they are).
    const double g = std::min(1.0, static_cast<double>(kGrabCutSize) / std::max(roi.width, roi.height));
    cv::Mat img_g, gc_g;
    if (g < 1.0) {
      const cv::Size sz(std::max(2, static_cast<int>(std::lround(roi.width * g))), std::max(2, static_cast<int>(std::lround(roi.height * g))));
      cv::resize(small(roi), img_g, sz, 0, 0, cv::INTER_AREA);
      cv::resize(gc(roi), gc_g, sz, 0, 0, cv::INTER_NEAREST);
    } else {
      img_g = small(roi).clone();
      gc_g = gc(roi).clone();
    }
    cv::Mat bgd, fgd;
    try {
      detail::reset_grabcut_rng();
      cv::grabCut(img_g, gc_g, cv::Rect(), bgd, fgd, options.grabcut_iterations, cv::GC_INIT_WITH_MASK);
      cv::Mat back;
      cv::resize(gc_g, back, roi.size(), 0, 0, cv::INTER_NEAREST);
      cv::Mat sub = gc(roi);
      for (int y = 0; y < sub.rows; ++y)
        for (int x = 0; x < sub.cols; ++x) {
          std::uint8_t& v = sub.at<std::uint8_t>(y, x);
          if (v == cv::GC_PR_FGD || v == cv::GC_PR_BGD) {
            const std::uint8_t b = back.at<std::uint8_t>(y, x);
            v = (b == cv::GC_FGD || b == cv::GC_PR_FGD) ? cv::GC_PR_FGD : cv::GC_PR_BGD;
          }
        }
    } catch (const cv::Exception&) {
      // Degenerate colour models (a single colour): keep the trimap's decision.
    }
  }
  cv::Mat fg = (gc == cv::GC_FGD) | (gc == cv::GC_PR_FGD);
  // Nothing of the tree lies below where the trunk meets the ground.
  for (int y = trunk_end; y < H; ++y)
    for (int x = 0; x < W; ++x)
      if (y >= horizon[static_cast<std::size_t>(x)]) fg.at<std::uint8_t>(y, x) = 0;
  cv::morphologyEx(fg, fg, cv::MORPH_CLOSE, join);
  // Keep the component holding the most sure-tree pixels.
  {
    cv::Mat l2;
    const int n2 = cv::connectedComponents(fg, l2, 8, CV_32S);
    std::vector<int> votes(static_cast<std::size_t>(n2), 0);
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x)
        if (before.at<std::uint8_t>(y, x) && fg.at<std::uint8_t>(y, x)) ++votes[static_cast<std::size_t>(l2.at<int>(y, x))];
    votes[0] = 0;
    const int best = static_cast<int>(std::max_element(votes.begin(), votes.end()) - votes.begin());
    fg = (l2 == best) & (best > 0 ? 255 : 0);
  }
  if (cv::countNonZero(fg) == 0) fg = before.clone();
  {
    cv::Mat hl, hst, hc;
    const int nh = cv::connectedComponentsWithStats(fg == 0, hl, hst, hc, 4, CV_32S);
    const double max_hole = kMaxHoleFrac * cv::countNonZero(fg);
    for (int i = 1; i < nh; ++i) {
      const int x0 = hst.at<int>(i, cv::CC_STAT_LEFT), y0 = hst.at<int>(i, cv::CC_STAT_TOP);
      const bool border = x0 == 0 || y0 == 0 || x0 + hst.at<int>(i, cv::CC_STAT_WIDTH) == W || y0 + hst.at<int>(i, cv::CC_STAT_HEIGHT) == H;
      if (!border && hst.at<int>(i, cv::CC_STAT_AREA) <= max_hole) fg.setTo(255, hl == i);
    }
  }

  // --- Confidence in [0, 1]: the product of what makes an automatic mask doubtful.
  //  * agreement: IoU of the colour/texture candidate with GrabCut's result (a large change means
  //    the colour models do not separate tree and background well);
  //  * separation: share of the mask's pixels far from every sky colour (grey crowns on grey skies);
  //  * ground: the tree reaches the horizon or the bottom of the photo (else it may be a blob of crown);
  //  * frame: each side other than the bottom that the mask touches (the tree is cut, or it is a
  //    forest line or wall running off the photo);
  //  * rivals: other candidates of comparable size, when the tree was chosen automatically.
  {
    const double inter = cv::countNonZero(fg & before), uni = cv::countNonZero(fg | before);
    const double agreement = uni > 0 ? inter / uni : 0;
    int clear = 0, total = 0;
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x)
        if (fg.at<std::uint8_t>(y, x)) {
          ++total;
          clear += dist.at<float>(y, x) > kSkyDistance * 2 ? 1 : 0;
        }
    const double separation = total > 0 ? static_cast<double>(clear) / total : 0;
    const cv::Rect fb = cv::boundingRect(fg);
    const int fbottom = fb.y + fb.height - 1;
    const int hx = horizon[static_cast<std::size_t>(std::clamp(trunk_x, 0, W - 1))];
    const bool grounded = fbottom >= std::min(hx, H - 1) - std::max(2, H / 50);
    int sides = 0;
    sides += fb.x <= 0 ? 1 : 0;
    sides += fb.x + fb.width >= W ? 1 : 0;
    sides += fb.y <= 0 ? 1 : 0;
    // Agreement counts up to 1 (no plateau: among confident masks it still ranks them); a side of
    // the frame is a weak cue (a crown cut by the frame is a correct mask of what is visible).
    double c = std::clamp((agreement - kAgreementFloor) / (1.0 - kAgreementFloor), 0.0, 1.0);
    c *= std::clamp(separation / 0.7, 0.0, 1.0);
    c *= grounded ? 1.0 : 0.6;
    c *= std::pow(kFrameSideFactor, sides);
    if (!options.pick && rivals > 1) c *= 0.85;
    result.confidence = std::clamp(c, 0.0, 1.0);
  }
  if (!options.pick && rivals > 1)
    warnings.push_back("took the tree nearest the centre of " + std::to_string(rivals) +
                       " candidates; --pick X,Y chooses another");

  cv::Mat up;
  if (s < 1.0) {
    cv::resize(fg, up, full.size(), 0, 0, cv::INTER_LINEAR);
    cv::threshold(up, up, 127, 255, cv::THRESH_BINARY);
  } else {
    up = fg;
  }
  result.mask = mat_to_mask(up);
  return result;
}

Mask segment_photo(const RgbImage& photo, const std::string& source, const MaskOptions& options,
                   std::vector<std::string>& warnings) {
  return segment_photo_scored(photo, source, options, warnings).mask;
}

}  // namespace treerecon
