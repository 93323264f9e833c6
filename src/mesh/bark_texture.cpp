// Procedural bark detail texture: tileable value noise (Perlin 1985 style lattice noise with
// smoothstep interpolation) warped into vertical furrows, encoded as PNG. The program serves
// the bytes made once and embedded at build time (data/textures/bark.png, cmake/EmbedBinary.cmake):
// making them cost ~45 ms of CPU per run, a quarter of `treerecon cloud` on a small scan (#15).
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "treerecon/core/png.h"
#include "treerecon/core/random.h"
#include "treerecon/mesh/tube_mesher.h"

namespace treerecon {

namespace {

constexpr int kWidth = 256;   // u, around the branch
constexpr int kHeight = 512;  // v, along the branch
constexpr double kPi = 3.14159265358979323846;

// Value noise on a periodic lattice so the texture tiles in u and v.
class TileNoise {
 public:
  TileNoise(int period_x, int period_y, std::uint64_t seed) : px_(period_x), py_(period_y) {
    Rng rng(seed);
    values_.resize(static_cast<std::size_t>(px_ * py_));
    for (auto& v : values_) v = rng.uniform();
  }
  // x, y in [0, 1): one period each.
  double at(double x, double y) const {
    const double fx = x * px_, fy = y * py_;
    const int ix = static_cast<int>(std::floor(fx)), iy = static_cast<int>(std::floor(fy));
    const double tx = smooth(fx - ix), ty = smooth(fy - iy);
    const double a = lattice(ix, iy), b = lattice(ix + 1, iy);
    const double c = lattice(ix, iy + 1), d = lattice(ix + 1, iy + 1);
    return (a + (b - a) * tx) * (1 - ty) + (c + (d - c) * tx) * ty;
  }

 private:
  static double smooth(double t) { return t * t * (3 - 2 * t); }
  double lattice(int x, int y) const {
    x = ((x % px_) + px_) % px_;
    y = ((y % py_) + py_) % py_;
    return values_[static_cast<std::size_t>(y * px_ + x)];
  }
  int px_, py_;
  std::vector<double> values_;
};

std::vector<std::uint8_t> make_png_now() {
  // Octaves: periods double, amplitudes halve; stretched along v (bark plates are long).
  std::vector<TileNoise> octaves;
  for (int o = 0; o < 4; ++o) octaves.emplace_back(6 << o, 4 << o, 0xBA5Cu + static_cast<std::uint64_t>(o));
  const TileNoise fine_a(32, 64, 0xF1E), fine_b(64, 128, 0xF1F);
  auto fbm = [&](double x, double y) {
    double sum = 0, amp = 0.5, norm = 0;
    for (const auto& n : octaves) {
      sum += amp * n.at(x, y);
      norm += amp;
      amp *= 0.5;
    }
    return sum / norm;
  };
  auto smoothstep = [](double a, double b, double x) {
    const double t = std::clamp((x - a) / (b - a), 0.0, 1.0);
    return t * t * (3 - 2 * t);
  };
  std::vector<std::uint8_t> rgb(static_cast<std::size_t>(kWidth * kHeight * 3));
  for (int y = 0; y < kHeight; ++y) {
    for (int x = 0; x < kWidth; ++x) {
      const double u = (x + 0.5) / kWidth, v = (y + 0.5) / kHeight;
      const double warp = fbm(u, v);
      // Furrows: 9 ridges around (an integer count keeps u tileable), wandering along v;
      // broad dark grooves between raised plates.
      const double ridge = std::abs(std::sin(kPi * (9.0 * u + 2.5 * (warp - 0.5))));
      const double plates = smoothstep(0.10, 0.70, ridge);
      const double grain = 0.6 * fine_a.at(u, v) + 0.4 * fine_b.at(u, v);
      const double value = std::clamp(0.42 + 0.40 * plates * (0.75 + 0.5 * grain) + 0.10 * (warp - 0.5), 0.0, 1.0);
      // Slightly warm grey: it multiplies the material's brown base colour.
      const double tint[3] = {1.0, 0.94, 0.86};
      for (int c = 0; c < 3; ++c) {
        rgb[static_cast<std::size_t>((y * kWidth + x) * 3 + c)] =
            static_cast<std::uint8_t>(std::lround(255.0 * value * tint[c]));
      }
    }
  }
  return png::encode(rgb.data(), kWidth, kHeight, 3);
}

}  // namespace

namespace detail {
extern const unsigned char bark_texture_png_data[];
extern const std::size_t bark_texture_png_data_size;
}  // namespace detail

std::vector<std::uint8_t> make_bark_texture_png() { return make_png_now(); }

const std::vector<std::uint8_t>& bark_texture_png() {
  // Built from the embedded bytes on first use (thread-safe static initialisation).
  static const std::vector<std::uint8_t> png(detail::bark_texture_png_data,
                                             detail::bark_texture_png_data + detail::bark_texture_png_data_size);
  return png;
}

void prefetch_bark_texture() { (void)bark_texture_png(); }

}  // namespace treerecon
