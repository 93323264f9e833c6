#pragma once
// LASzip item decoders (decoding side only), after laz-rs (las/point0.rs v2, gps.rs v2,
// rgb.rs v2/v3, nir.rs v3, extra_bytes.rs v2/v3, point6.rs v3; MIT/Apache-2.0).
// Pointwise items (v2) share one arithmetic decoder; layered items (v3) own one decoder per
// layer. Internal to the io module.
#include <array>
#include <cstdint>
#include <cstring>
#include <vector>

#include "io/laz_codec.h"

namespace treerecon::io::laz {

template <class T>
inline T load(const std::uint8_t* p) {
  T v;
  std::memcpy(&v, p, sizeof(T));
  return v;
}
template <class T>
inline void store(std::uint8_t* p, T v) {
  std::memcpy(p, &v, sizeof(T));
}

// Context tables of LASzip (laz-rs las/utils.rs): which return of how many.
extern const std::uint8_t kNumberReturnMap[8][8];
extern const std::uint8_t kNumberReturnLevel[8][8];
extern const std::uint8_t kNumberReturnMap6Ctx[16][16];
extern const std::uint8_t kNumberReturnLevel8Ctx[16][16];

// ---- pointwise (point10 v2 family) ----

class Point10V2 {
 public:
  static constexpr int kSize = 20;
  void first(const std::uint8_t* raw);
  void decode(ArithmeticDecoder& dec, std::uint8_t* out);

 private:
  std::int32_t x_ = 0, y_ = 0, z_ = 0;
  std::uint16_t intensity_ = 0;
  std::uint8_t bits_ = 0, classification_ = 0, user_data_ = 0;
  std::int8_t scan_angle_ = 0;
  std::uint16_t source_id_ = 0;
  std::uint16_t last_intensity_[16] = {};
  Median5 last_x_diff_[16], last_y_diff_[16];
  std::int32_t last_height_[8] = {};
  SymbolModel changed_values_{64};
  LazyModel scan_angle_models_[2];
  LazyModel bit_byte_[256], classification_models_[256], user_data_models_[256];
  IntegerDecompressor ic_intensity_{16, 4}, ic_source_id_{16, 1}, ic_dx_{32, 2}, ic_dy_{32, 22}, ic_z_{32, 20};
};

class GpsTimeV2 {
 public:
  static constexpr int kSize = 8;
  void first(const std::uint8_t* raw);
  void decode(ArithmeticDecoder& dec, std::uint8_t* out);

 private:
  SymbolModel multi_{516}, zero_diff_{6};  // LASZIP_GPSTIME_MULTI_TOTAL = 500 + 10 + 6
  IntegerDecompressor ic_{32, 9};
  int last_ = 0, next_ = 0;
  std::int64_t times_[4] = {};
  std::int32_t diffs_[4] = {};
  std::int32_t extreme_[4] = {};
};

struct RgbModels {
  SymbolModel used{128};
  SymbolModel bytes[6] = {SymbolModel(256), SymbolModel(256), SymbolModel(256),
                          SymbolModel(256), SymbolModel(256), SymbolModel(256)};
};
struct Rgb {
  std::uint16_t r = 0, g = 0, b = 0;
};
Rgb decode_rgb(ArithmeticDecoder& dec, RgbModels& m, const Rgb& last);

class RgbV2 {
 public:
  static constexpr int kSize = 6;
  void first(const std::uint8_t* raw);
  void decode(ArithmeticDecoder& dec, std::uint8_t* out);

 private:
  Rgb last_;
  RgbModels models_;
};

class BytesV2 {
 public:
  explicit BytesV2(int count) : last_(static_cast<std::size_t>(count)), models_(static_cast<std::size_t>(count)) {}
  void first(const std::uint8_t* raw);
  void decode(ArithmeticDecoder& dec, std::uint8_t* out);

 private:
  std::vector<std::uint8_t> last_;
  std::vector<LazyModel> models_;
};

// ---- layered (point14 v3 family) ----

// One layer: its bytes in the chunk and whether it holds anything (an empty layer means the
// field never changed in the chunk).
struct Layer {
  const std::uint8_t* begin = nullptr;
  std::uint32_t size = 0;
  ArithmeticDecoder dec;
  bool active = false;
  void start() {
    active = size > 0;
    if (active) dec.init(begin, begin + size);
  }
};

// The fields of a point14 record (LAS 1.4 formats 6-10, its first 30 bytes), as the layered
// coder predicts them; shared by the decoder and the test encoder.
struct Point14Fields {
  std::int32_t x = 0, y = 0, z = 0;
  std::uint16_t intensity = 0;
  std::uint8_t returns = 0, flags = 0, classification = 0, user_data = 0;
  std::int16_t scan_angle = 0;
  std::uint16_t source_id = 0;
  std::int64_t gps = 0;  // bits of the double
  bool gps_changed = false;
  static Point14Fields from_bytes(const std::uint8_t* raw);
};

class Point14V3 {
 public:
  static constexpr int kSize = 30;
  static constexpr int kLayers = 9;
  // Return the context of the other items: the first point's scanner channel; then the new
  // channel on points where it changes and 0 on the others (LASzip resets it every point).
  int first(const std::uint8_t* raw);
  int decode(std::uint8_t* out);
  Layer layers[kLayers];  // xy+returns+channel, z, class, flags, intensity, angle, user, source, gps

 private:
  using Point = Point14Fields;
  struct Context {
    bool unused = true;
    Point last;
    std::uint16_t last_intensity[8] = {};
    Median5 last_x_diff[12], last_y_diff[12];
    std::int32_t last_z[8] = {};
    SymbolModel changed_values[8] = {SymbolModel(128), SymbolModel(128), SymbolModel(128), SymbolModel(128),
                                     SymbolModel(128), SymbolModel(128), SymbolModel(128), SymbolModel(128)};
    SymbolModel scanner_channel{3};
    LazyModel number_of_returns[16], return_number[16];
    SymbolModel return_number_gps_same{13};
    LazyModel classification[64], flags[64], user_data[64];
    SymbolModel gps_multi{515}, gps_no_diff{5};  // 500 + 10 + 5
    IntegerDecompressor ic_dx{32, 2}, ic_dy{32, 22}, ic_z{32, 20}, ic_intensity{16, 4}, ic_scan_angle{16, 2},
        ic_source_id{16, 1}, ic_gps{32, 9};
    int gps_last = 0, gps_next = 0;
    std::int64_t gps_times[4] = {};
    std::int32_t gps_diffs[4] = {};
    std::int32_t gps_extreme[4] = {};
    void init_from(const Point& p);
  };
  void read_gps(Context& c);
  std::unique_ptr<Context> contexts_[4];
  int current_ = 0;
};

class RgbV3 {
 public:
  static constexpr int kSize = 6;
  void first(const std::uint8_t* raw, int context);
  void decode(std::uint8_t* out, int context);
  Layer layer;

 private:
  std::unique_ptr<RgbModels> models_[4];
  Rgb last_[4];
  int last_context_ = 0;
};

class NirV3 {
 public:
  static constexpr int kSize = 2;
  void first(const std::uint8_t* raw, int context);
  void decode(std::uint8_t* out, int context);
  Layer layer;

 private:
  struct Models {
    SymbolModel used{4}, low{256}, high{256};
  };
  std::unique_ptr<Models> models_[4];
  std::uint16_t last_[4] = {};
  int last_context_ = 0;
};

class BytesV3 {
 public:
  explicit BytesV3(int count);
  void first(const std::uint8_t* raw, int context);
  void decode(std::uint8_t* out, int context);
  std::vector<Layer> layers;

 private:
  std::size_t count_;
  std::vector<LazyModel> models_[4];
  bool used_[4] = {};
  std::vector<std::uint8_t> last_[4];
  int last_context_ = 0;
};

}  // namespace treerecon::io::laz
