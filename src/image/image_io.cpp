#include <algorithm>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "treerecon/core/error.h"
#include "treerecon/core/file.h"
#include "treerecon/image/image.h"

namespace treerecon {

std::size_t Mask::count() const {
  return static_cast<std::size_t>(std::count_if(pixels.begin(), pixels.end(), [](std::uint8_t v) { return v != 0; }));
}

double mask_iou(const Mask& a, const Mask& b) {
  if (a.width != b.width || a.height != b.height) throw InternalError("mask_iou", "masks differ in size");
  std::size_t inter = 0, uni = 0;
  for (std::size_t i = 0; i < a.pixels.size(); ++i) {
    const bool x = a.pixels[i] != 0, y = b.pixels[i] != 0;
    inter += (x && y) ? 1 : 0;
    uni += (x || y) ? 1 : 0;
  }
  return uni == 0 ? 1.0 : static_cast<double>(inter) / static_cast<double>(uni);
}

LoadedImage load_image(const std::string& path) {
  const std::vector<std::uint8_t> bytes = read_file_bytes(path);
  if (bytes.empty()) throw InputError(path, "empty file, not an image");
  cv::Mat raw;
  try {
    raw = cv::imdecode(cv::Mat(1, static_cast<int>(bytes.size()), CV_8U, const_cast<std::uint8_t*>(bytes.data())),
                       cv::IMREAD_UNCHANGED);
  } catch (const cv::Exception& e) {
    throw InputError(path, std::string("cannot decode the image: ") + e.what());
  }
  if (raw.empty()) throw InputError(path, "not a decodable image (corrupt, truncated or unsupported format)");
  // libjpeg decodes truncated files with a grey tail and only warns: check the end marker.
  const bool jpeg = bytes.size() >= 3 && bytes[0] == 0xFF && bytes[1] == 0xD8 && bytes[2] == 0xFF;
  if (jpeg) {
    std::size_t end = bytes.size();
    while (end > 2 && bytes[end - 1] == 0) --end;  // tolerate zero padding
    if (end < 2 || bytes[end - 2] != 0xFF || bytes[end - 1] != 0xD9)
      throw InputError(path, "truncated JPEG (no end-of-image marker)");
  }
  if (raw.dims != 2 || raw.cols < 1 || raw.rows < 1) throw InputError(path, "not a 2D image");
  if (raw.cols > 20000 || raw.rows > 20000) throw InputError(path, "image larger than 20000 pixels on a side");

  LoadedImage out;
  out.channels = raw.channels();
  const int depth = raw.depth();
  cv::Mat img8;
  if (depth == CV_8U) {
    out.bit_depth = 8;
    img8 = raw;
  } else if (depth == CV_16U) {
    out.bit_depth = 16;
    raw.convertTo(img8, CV_8U, 1.0 / 257.0);
  } else if (depth == CV_32F) {
    out.bit_depth = 32;
    raw.convertTo(img8, CV_8U, 255.0);
  } else {
    throw InputError(path, "unsupported pixel depth");
  }
  cv::Mat rgb;
  cv::Mat alpha;
  switch (img8.channels()) {
    case 1: cv::cvtColor(img8, rgb, cv::COLOR_GRAY2RGB); break;
    case 2: {
      std::vector<cv::Mat> ch;
      cv::split(img8, ch);
      cv::cvtColor(ch[0], rgb, cv::COLOR_GRAY2RGB);
      alpha = ch[1];
      break;
    }
    case 3: cv::cvtColor(img8, rgb, cv::COLOR_BGR2RGB); break;
    case 4: {
      cv::cvtColor(img8, rgb, cv::COLOR_BGRA2RGB);
      cv::extractChannel(img8, alpha, 3);
      break;
    }
    default: throw InputError(path, "unsupported channel count " + std::to_string(img8.channels()));
  }
  out.rgb.width = rgb.cols;
  out.rgb.height = rgb.rows;
  out.rgb.pixels.assign(rgb.data, rgb.data + rgb.total() * 3);
  if (!alpha.empty()) {
    double lo = 0, hi = 0;
    cv::minMaxLoc(alpha, &lo, &hi);
    if (lo < 255.0) {
      out.has_transparency = true;
      out.alpha = Mask(alpha.cols, alpha.rows);
      for (int y = 0; y < alpha.rows; ++y)
        for (int x = 0; x < alpha.cols; ++x) out.alpha.set(x, y, alpha.at<std::uint8_t>(y, x) >= 128);
    }
  }
  // Mask autodetection: every pixel grey and within 16 levels of black or white.
  bool bw = true;
  for (std::size_t i = 0; i + 2 < out.rgb.pixels.size() && bw; i += 3) {
    const int r = out.rgb.pixels[i], g = out.rgb.pixels[i + 1], b = out.rgb.pixels[i + 2];
    if (std::max({std::abs(r - g), std::abs(g - b), std::abs(r - b)}) > 16) bw = false;
    if (r > 16 && r < 239) bw = false;
  }
  out.looks_like_mask = bw;
  return out;
}

namespace {
std::vector<std::uint8_t> encode(const cv::Mat& m) {
  std::vector<std::uint8_t> buf;
  bool ok = false;
  try {
    ok = cv::imencode(".png", m, buf);
  } catch (const cv::Exception& e) {
    throw IoError("png", std::string("cannot encode PNG: ") + e.what());
  }
  if (!ok) throw IoError("png", "cannot encode PNG");
  return buf;
}
void write_bytes(const std::string& path, const std::vector<std::uint8_t>& bytes) {
  write_file_atomically(path, [&](std::ostream& out) {
    out.write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
  });
}
}  // namespace

std::vector<std::uint8_t> encode_png(const RgbImage& image) {
  if (image.empty()) throw InternalError("png", "empty image");
  cv::Mat rgb(image.height, image.width, CV_8UC3, const_cast<std::uint8_t*>(image.pixels.data()));
  cv::Mat bgr;
  cv::cvtColor(rgb, bgr, cv::COLOR_RGB2BGR);
  return encode(bgr);
}

std::vector<std::uint8_t> encode_png(const Mask& mask) {
  if (mask.empty()) throw InternalError("png", "empty mask");
  return encode(cv::Mat(mask.height, mask.width, CV_8UC1, const_cast<std::uint8_t*>(mask.pixels.data())));
}

void write_png(const std::string& path, const RgbImage& image) { write_bytes(path, encode_png(image)); }
void write_png(const std::string& path, const Mask& mask) { write_bytes(path, encode_png(mask)); }

}  // namespace treerecon
