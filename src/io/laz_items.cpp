// LASzip item decoders; see laz_items.h. Field layouts: ASPRS LAS 1.4 R15, point data record
// formats 0 (20 bytes) and 6 (30 bytes). The model contexts and predictions follow laz-rs
// (MIT/Apache-2.0) so the decoded bytes are LASzip's, bit for bit.
#include "io/laz_items.h"

#include <algorithm>

namespace treerecon::io::laz {

// clang-format off
const std::uint8_t kNumberReturnMap[8][8] = {
    {15, 14, 13, 12, 11, 10, 9, 8}, {14, 0, 1, 3, 6, 10, 10, 9}, {13, 1, 2, 4, 7, 11, 11, 10},
    {12, 3, 4, 5, 8, 12, 12, 11},   {11, 6, 7, 8, 9, 13, 13, 12}, {10, 10, 11, 12, 13, 14, 14, 13},
    {9, 10, 11, 12, 13, 14, 15, 14}, {8, 9, 10, 11, 12, 13, 14, 15}};
const std::uint8_t kNumberReturnLevel[8][8] = {
    {0, 1, 2, 3, 4, 5, 6, 7}, {1, 0, 1, 2, 3, 4, 5, 6}, {2, 1, 0, 1, 2, 3, 4, 5}, {3, 2, 1, 0, 1, 2, 3, 4},
    {4, 3, 2, 1, 0, 1, 2, 3}, {5, 4, 3, 2, 1, 0, 1, 2}, {6, 5, 4, 3, 2, 1, 0, 1}, {7, 6, 5, 4, 3, 2, 1, 0}};
const std::uint8_t kNumberReturnMap6Ctx[16][16] = {
    {0, 1, 2, 3, 4, 5, 3, 4, 4, 5, 5, 5, 5, 5, 5, 5}, {1, 0, 1, 3, 3, 3, 3, 3, 3, 3, 3, 3, 3, 3, 3, 3},
    {2, 1, 2, 4, 4, 4, 4, 4, 4, 4, 4, 3, 3, 3, 3, 3}, {3, 3, 4, 5, 4, 4, 4, 4, 4, 4, 4, 4, 4, 4, 4, 4},
    {4, 3, 4, 4, 5, 4, 4, 4, 4, 4, 4, 4, 4, 4, 4, 4}, {5, 3, 4, 4, 4, 5, 4, 4, 4, 4, 4, 4, 4, 4, 4, 4},
    {3, 3, 4, 4, 4, 4, 5, 4, 4, 4, 4, 4, 4, 4, 4, 4}, {4, 3, 4, 4, 4, 4, 4, 5, 4, 4, 4, 4, 4, 4, 4, 4},
    {4, 3, 4, 4, 4, 4, 4, 4, 5, 4, 4, 4, 4, 4, 4, 4}, {5, 3, 4, 4, 4, 4, 4, 4, 4, 5, 4, 4, 4, 4, 4, 4},
    {5, 3, 4, 4, 4, 4, 4, 4, 4, 4, 5, 4, 4, 4, 4, 4}, {5, 3, 3, 4, 4, 4, 4, 4, 4, 4, 4, 5, 5, 4, 4, 4},
    {5, 3, 3, 4, 4, 4, 4, 4, 4, 4, 4, 5, 5, 5, 4, 4}, {5, 3, 3, 4, 4, 4, 4, 4, 4, 4, 4, 4, 5, 5, 5, 4},
    {5, 3, 3, 4, 4, 4, 4, 4, 4, 4, 4, 4, 4, 5, 5, 5}, {5, 3, 3, 4, 4, 4, 4, 4, 4, 4, 4, 4, 4, 4, 5, 5}};
const std::uint8_t kNumberReturnLevel8Ctx[16][16] = {
    {0, 1, 2, 3, 4, 5, 6, 7, 7, 7, 7, 7, 7, 7, 7, 7}, {1, 0, 1, 2, 3, 4, 5, 6, 7, 7, 7, 7, 7, 7, 7, 7},
    {2, 1, 0, 1, 2, 3, 4, 5, 6, 7, 7, 7, 7, 7, 7, 7}, {3, 2, 1, 0, 1, 2, 3, 4, 5, 6, 7, 7, 7, 7, 7, 7},
    {4, 3, 2, 1, 0, 1, 2, 3, 4, 5, 6, 7, 7, 7, 7, 7}, {5, 4, 3, 2, 1, 0, 1, 2, 3, 4, 5, 6, 7, 7, 7, 7},
    {6, 5, 4, 3, 2, 1, 0, 1, 2, 3, 4, 5, 6, 7, 7, 7}, {7, 6, 5, 4, 3, 2, 1, 0, 1, 2, 3, 4, 5, 6, 7, 7},
    {7, 7, 6, 5, 4, 3, 2, 1, 0, 1, 2, 3, 4, 5, 6, 7}, {7, 7, 7, 6, 5, 4, 3, 2, 1, 0, 1, 2, 3, 4, 5, 6},
    {7, 7, 7, 7, 6, 5, 4, 3, 2, 1, 0, 1, 2, 3, 4, 5}, {7, 7, 7, 7, 7, 6, 5, 4, 3, 2, 1, 0, 1, 2, 3, 4},
    {7, 7, 7, 7, 7, 7, 6, 5, 4, 3, 2, 1, 0, 1, 2, 3}, {7, 7, 7, 7, 7, 7, 7, 6, 5, 4, 3, 2, 1, 0, 1, 2},
    {7, 7, 7, 7, 7, 7, 7, 7, 6, 5, 4, 3, 2, 1, 0, 1}, {7, 7, 7, 7, 7, 7, 7, 7, 7, 6, 5, 4, 3, 2, 1, 0}};
// clang-format on

namespace {

// GPS time coder constants (LASzip LASZIP_GPSTIME_*).
constexpr std::int32_t kGpsMulti = 500;
constexpr std::int32_t kGpsMultiMinus = -10;
constexpr std::int32_t kGpsMultiUnchanged = kGpsMulti - kGpsMultiMinus + 1;  // point10 v2
constexpr std::int32_t kGpsMultiCodeFull = kGpsMulti - kGpsMultiMinus + 2;   // point10 v2
constexpr std::int32_t kGpsMultiCodeFull14 = kGpsMulti - kGpsMultiMinus + 1;  // point14 v3

inline std::uint32_t zero_bit0(std::uint32_t n) { return n & 0xFFFFFFFEu; }
inline std::uint8_t clamp_u8(int v) { return static_cast<std::uint8_t>(std::clamp(v, 0, 255)); }
inline std::int32_t mul32(std::int32_t a, std::int32_t b) {  // wrapping, as LASzip's I32 product
  return static_cast<std::int32_t>(static_cast<std::uint32_t>(a) * static_cast<std::uint32_t>(b));
}
inline std::int32_t add32(std::int32_t a, std::int32_t b) {
  return static_cast<std::int32_t>(static_cast<std::uint32_t>(a) + static_cast<std::uint32_t>(b));
}
inline std::int64_t add64(std::int64_t a, std::int64_t b) {
  return static_cast<std::int64_t>(static_cast<std::uint64_t>(a) + static_cast<std::uint64_t>(b));
}

}  // namespace

// ---------------------------------------------------------------- point10 v2

void Point10V2::first(const std::uint8_t* raw) {
  x_ = load<std::int32_t>(raw);
  y_ = load<std::int32_t>(raw + 4);
  z_ = load<std::int32_t>(raw + 8);
  intensity_ = 0;  // LASzip starts the intensity prediction from 0, not the first point's
  bits_ = raw[14];
  classification_ = raw[15];
  scan_angle_ = static_cast<std::int8_t>(raw[16]);
  user_data_ = raw[17];
  source_id_ = load<std::uint16_t>(raw + 18);
}

void Point10V2::decode(ArithmeticDecoder& dec, std::uint8_t* out) {
  const std::uint32_t changed = dec.decode_symbol(changed_values_);
  std::uint32_t m, l;
  int n;
  if (changed != 0) {
    if (changed & 32) bits_ = static_cast<std::uint8_t>(dec.decode_symbol(bit_byte_[bits_].get(256)));
    const int r = bits_ & 7;
    n = (bits_ >> 3) & 7;
    m = kNumberReturnMap[n][r];
    l = kNumberReturnLevel[n][r];
    if (changed & 16) {
      intensity_ = static_cast<std::uint16_t>(ic_intensity_.decompress(dec, last_intensity_[m], m < 3 ? m : 3));
      last_intensity_[m] = intensity_;
    } else {
      intensity_ = last_intensity_[m];
    }
    if (changed & 8) classification_ = static_cast<std::uint8_t>(dec.decode_symbol(classification_models_[classification_].get(256)));
    if (changed & 4) {
      const int scan_direction = (bits_ >> 6) & 1;
      const auto delta = static_cast<std::uint8_t>(dec.decode_symbol(scan_angle_models_[scan_direction].get(256)));
      scan_angle_ = static_cast<std::int8_t>(static_cast<std::uint8_t>(scan_angle_) + delta);
    }
    if (changed & 2) user_data_ = static_cast<std::uint8_t>(dec.decode_symbol(user_data_models_[user_data_].get(256)));
    if (changed & 1) source_id_ = static_cast<std::uint16_t>(ic_source_id_.decompress(dec, source_id_, 0));
  } else {
    const int r = bits_ & 7;
    n = (bits_ >> 3) & 7;
    m = kNumberReturnMap[n][r];
    l = kNumberReturnLevel[n][r];
  }
  const std::uint32_t single = n == 1 ? 1u : 0u;
  std::int32_t diff = ic_dx_.decompress(dec, last_x_diff_[m].get(), single);
  x_ = add32(x_, diff);
  last_x_diff_[m].add(diff);
  std::uint32_t k_bits = ic_dx_.k();
  diff = ic_dy_.decompress(dec, last_y_diff_[m].get(), single + (k_bits < 20 ? zero_bit0(k_bits) : 20));
  y_ = add32(y_, diff);
  last_y_diff_[m].add(diff);
  k_bits = (ic_dx_.k() + ic_dy_.k()) / 2;
  z_ = ic_z_.decompress(dec, last_height_[l], single + (k_bits < 18 ? zero_bit0(k_bits) : 18));
  last_height_[l] = z_;

  store(out, x_);
  store(out + 4, y_);
  store(out + 8, z_);
  store(out + 12, intensity_);
  out[14] = bits_;
  out[15] = classification_;
  out[16] = static_cast<std::uint8_t>(scan_angle_);
  out[17] = user_data_;
  store(out + 18, source_id_);
}

// ---------------------------------------------------------------- gps time v2

void GpsTimeV2::first(const std::uint8_t* raw) { times_[0] = load<std::int64_t>(raw); }

void GpsTimeV2::decode(ArithmeticDecoder& dec, std::uint8_t* out) {
  for (int guard = 0; guard < 8; ++guard) {  // a sequence switch decodes again (at most 3 in a row in valid data)
    if (diffs_[last_] == 0) {
      const auto multi = static_cast<std::int32_t>(dec.decode_symbol(zero_diff_));
      if (multi == 1) {  // the difference fits 32 bits
        diffs_[last_] = ic_.decompress(dec, 0, 0);
        times_[last_] = add64(times_[last_], diffs_[last_]);
        extreme_[last_] = 0;
      } else if (multi == 2) {  // a new sequence
        next_ = (next_ + 1) & 3;
        const std::int32_t high = ic_.decompress(dec, static_cast<std::int32_t>(times_[last_] >> 32), 8);
        times_[next_] = static_cast<std::int64_t>((static_cast<std::uint64_t>(static_cast<std::uint32_t>(high)) << 32) |
                                                  dec.read_int());
        last_ = next_;
        diffs_[last_] = 0;
        extreme_[last_] = 0;
      } else if (multi > 2) {  // switch to another sequence
        last_ = (last_ + multi - 2) & 3;
        continue;
      }
    } else {
      auto multi = static_cast<std::int32_t>(dec.decode_symbol(multi_));
      if (multi == 1) {
        times_[last_] = add64(times_[last_], ic_.decompress(dec, diffs_[last_], 1));
        extreme_[last_] = 0;
      } else if (multi < kGpsMultiUnchanged) {
        std::int32_t diff;
        if (multi == 0) {
          diff = ic_.decompress(dec, 0, 7);
          if (++extreme_[last_] > 3) {
            diffs_[last_] = diff;
            extreme_[last_] = 0;
          }
        } else if (multi < kGpsMulti) {
          diff = ic_.decompress(dec, mul32(multi, diffs_[last_]), multi < 10 ? 2 : 3);
        } else if (multi == kGpsMulti) {
          diff = ic_.decompress(dec, mul32(multi, diffs_[last_]), 4);
          if (++extreme_[last_] > 3) {
            diffs_[last_] = diff;
            extreme_[last_] = 0;
          }
        } else {
          multi = kGpsMulti - multi;
          if (multi > kGpsMultiMinus) {
            diff = ic_.decompress(dec, mul32(multi, diffs_[last_]), 5);
          } else {
            diff = ic_.decompress(dec, mul32(kGpsMultiMinus, diffs_[last_]), 6);
            if (++extreme_[last_] > 3) {
              diffs_[last_] = diff;
              extreme_[last_] = 0;
            }
          }
        }
        times_[last_] = add64(times_[last_], diff);
      } else if (multi == kGpsMultiCodeFull) {
        next_ = (next_ + 1) & 3;
        const std::int32_t high = ic_.decompress(dec, static_cast<std::int32_t>(times_[last_] >> 32), 8);
        times_[next_] = static_cast<std::int64_t>((static_cast<std::uint64_t>(static_cast<std::uint32_t>(high)) << 32) |
                                                  dec.read_int());
        last_ = next_;
        diffs_[last_] = 0;
        extreme_[last_] = 0;
      } else if (multi > kGpsMultiCodeFull) {
        last_ = (last_ + multi - kGpsMultiCodeFull) & 3;
        continue;
      }
    }
    store(out, times_[last_]);
    return;
  }
  throw DataError{"GPS time sequence switches loop"};
}

// ---------------------------------------------------------------- rgb v2 / v3

Rgb decode_rgb(ArithmeticDecoder& dec, RgbModels& m, const Rgb& last) {
  const std::uint32_t sym = dec.decode_symbol(m.used);
  Rgb v;
  auto lo = [](std::uint16_t c) { return static_cast<int>(c & 0xFF); };
  auto hi = [](std::uint16_t c) { return static_cast<int>(c >> 8); };
  auto add8 = [](std::uint32_t corr, int base) { return static_cast<std::uint16_t>((corr + static_cast<std::uint32_t>(base)) & 0xFF); };
  v.r = (sym & 1) ? add8(dec.decode_symbol(m.bytes[0]), lo(last.r)) : static_cast<std::uint16_t>(last.r & 0xFF);
  v.r |= (sym & 2) ? static_cast<std::uint16_t>(add8(dec.decode_symbol(m.bytes[1]), hi(last.r)) << 8)
                   : static_cast<std::uint16_t>(last.r & 0xFF00);
  if (sym & 64) {  // the colour is not grey: green and blue are predicted from red's change
    int diff = lo(v.r) - lo(last.r);
    v.g = (sym & 4) ? add8(dec.decode_symbol(m.bytes[2]), clamp_u8(diff + lo(last.g))) : static_cast<std::uint16_t>(last.g & 0xFF);
    if (sym & 16) {
      const std::uint32_t corr = dec.decode_symbol(m.bytes[4]);
      diff = (diff + lo(v.g) - lo(last.g)) / 2;
      v.b = add8(corr, clamp_u8(diff + lo(last.b)));
    } else {
      v.b = static_cast<std::uint16_t>(last.b & 0xFF);
    }
    diff = hi(v.r) - hi(last.r);
    v.g |= (sym & 8) ? static_cast<std::uint16_t>(add8(dec.decode_symbol(m.bytes[3]), clamp_u8(diff + hi(last.g))) << 8)
                     : static_cast<std::uint16_t>(last.g & 0xFF00);
    if (sym & 32) {
      const std::uint32_t corr = dec.decode_symbol(m.bytes[5]);
      diff = (diff + hi(v.g) - hi(last.g)) / 2;
      v.b |= static_cast<std::uint16_t>(add8(corr, clamp_u8(diff + hi(last.b))) << 8);
    } else {
      v.b |= static_cast<std::uint16_t>(last.b & 0xFF00);
    }
  } else {
    v.g = v.r;
    v.b = v.r;
  }
  return v;
}

namespace {
Rgb load_rgb(const std::uint8_t* p) { return {load<std::uint16_t>(p), load<std::uint16_t>(p + 2), load<std::uint16_t>(p + 4)}; }
void store_rgb(std::uint8_t* p, const Rgb& c) {
  store(p, c.r);
  store(p + 2, c.g);
  store(p + 4, c.b);
}
}  // namespace

void RgbV2::first(const std::uint8_t* raw) { last_ = load_rgb(raw); }
void RgbV2::decode(ArithmeticDecoder& dec, std::uint8_t* out) {
  last_ = decode_rgb(dec, models_, last_);
  store_rgb(out, last_);
}

void RgbV3::first(const std::uint8_t* raw, int context) {
  last_[context] = load_rgb(raw);
  models_[context] = std::make_unique<RgbModels>();
  last_context_ = context;
}

void RgbV3::decode(std::uint8_t* out, int context) {
  // As LASzip, laz-perf and laz-rs: `context` is the scanner channel on points where it
  // changed and 0 on the others (Point14V3::decode); the models follow it, but the predicting
  // colour moves to the new context only when that context is used for the first time.
  Rgb* last = &last_[last_context_];
  if (last_context_ != context) {
    last_context_ = context;
    if (!models_[context]) {
      models_[context] = std::make_unique<RgbModels>();
      last_[context] = *last;
      last = &last_[context];
    }
  }
  if (layer.active) *last = decode_rgb(layer.dec, *models_[last_context_], *last);
  store_rgb(out, *last);
}

// ---------------------------------------------------------------- nir v3

void NirV3::first(const std::uint8_t* raw, int context) {
  last_[context] = load<std::uint16_t>(raw);
  models_[context] = std::make_unique<Models>();
  last_context_ = context;
}

void NirV3::decode(std::uint8_t* out, int context) {
  std::uint16_t* last = &last_[last_context_];  // context switch as RgbV3::decode
  if (last_context_ != context) {
    last_context_ = context;
    if (!models_[context]) {
      models_[context] = std::make_unique<Models>();
      last_[context] = *last;
      last = &last_[context];
    }
  }
  if (layer.active) {
    Models& m = *models_[last_context_];
    const std::uint32_t sym = layer.dec.decode_symbol(m.used);
    std::uint16_t v;
    if (sym & 1) v = static_cast<std::uint16_t>((layer.dec.decode_symbol(m.low) + (*last & 0xFFu)) & 0xFFu);
    else v = static_cast<std::uint16_t>(*last & 0xFF);
    if (sym & 2) v = static_cast<std::uint16_t>(v | (((layer.dec.decode_symbol(m.high) + (*last >> 8)) & 0xFFu) << 8));
    else v = static_cast<std::uint16_t>(v | (*last & 0xFF00));
    *last = v;
  }
  store(out, *last);
}

// ---------------------------------------------------------------- extra bytes v2 / v3

void BytesV2::first(const std::uint8_t* raw) { std::memcpy(last_.data(), raw, last_.size()); }
void BytesV2::decode(ArithmeticDecoder& dec, std::uint8_t* out) {
  for (std::size_t i = 0; i < last_.size(); ++i) {
    last_[i] = static_cast<std::uint8_t>(last_[i] + dec.decode_symbol(models_[i].get(256)));
  }
  std::memcpy(out, last_.data(), last_.size());
}

BytesV3::BytesV3(int count) : layers(static_cast<std::size_t>(count)), count_(static_cast<std::size_t>(count)) {
  for (int c = 0; c < 4; ++c) {
    models_[c] = std::vector<LazyModel>(count_);
    last_[c].assign(count_, 0);
  }
}

void BytesV3::first(const std::uint8_t* raw, int context) {
  std::memcpy(last_[context].data(), raw, count_);
  used_[context] = true;
  last_context_ = context;
}

void BytesV3::decode(std::uint8_t* out, int context) {
  std::vector<std::uint8_t>* last = &last_[last_context_];  // context switch as RgbV3::decode
  if (last_context_ != context) {
    last_context_ = context;
    if (!used_[context]) {
      used_[context] = true;
      last_[context] = *last;
      last = &last_[context];
    }
  }
  for (std::size_t i = 0; i < count_; ++i) {
    if (layers[i].active) {
      (*last)[i] = static_cast<std::uint8_t>((*last)[i] + layers[i].dec.decode_symbol(models_[context][i].get(256)));
    }
  }
  std::memcpy(out, last->data(), count_);
}

// ---------------------------------------------------------------- point14 v3

void Point14V3::Context::init_from(const Point& p) {
  unused = false;
  last = p;
  last.gps_changed = false;
  std::fill(std::begin(last_intensity), std::end(last_intensity), p.intensity);
  std::fill(std::begin(last_z), std::end(last_z), p.z);
  gps_times[0] = p.gps;
}

Point14Fields Point14Fields::from_bytes(const std::uint8_t* raw) {
  Point14Fields p;
  p.x = load<std::int32_t>(raw);
  p.y = load<std::int32_t>(raw + 4);
  p.z = load<std::int32_t>(raw + 8);
  p.intensity = load<std::uint16_t>(raw + 12);
  p.returns = raw[14];
  p.flags = raw[15];
  p.classification = raw[16];
  p.user_data = raw[17];
  p.scan_angle = load<std::int16_t>(raw + 18);
  p.source_id = load<std::uint16_t>(raw + 20);
  p.gps = load<std::int64_t>(raw + 22);
  return p;
}

int Point14V3::first(const std::uint8_t* raw) {
  const Point p = Point14Fields::from_bytes(raw);
  current_ = (p.flags >> 4) & 3;
  contexts_[current_] = std::make_unique<Context>();
  contexts_[current_]->init_from(p);
  return current_;
}

void Point14V3::read_gps(Context& c) {
  Layer& g = layers[8];
  for (int guard = 0; guard < 8; ++guard) {
    const int last = c.gps_last;
    if (c.gps_diffs[last] == 0) {
      const auto multi = static_cast<std::int32_t>(g.dec.decode_symbol(c.gps_no_diff));
      if (multi == 0) {  // fits 32 bits
        c.gps_diffs[last] = c.ic_gps.decompress(g.dec, 0, 0);
        c.gps_times[last] = add64(c.gps_times[last], c.gps_diffs[last]);
        c.gps_extreme[last] = 0;
      } else if (multi == 1) {  // a new sequence
        c.gps_next = (c.gps_next + 1) & 3;
        const std::int32_t high = c.ic_gps.decompress(g.dec, static_cast<std::int32_t>(c.gps_times[last] >> 32), 8);
        c.gps_times[c.gps_next] = static_cast<std::int64_t>(
            (static_cast<std::uint64_t>(static_cast<std::uint32_t>(high)) << 32) | g.dec.read_int());
        c.gps_last = c.gps_next;
        c.gps_diffs[c.gps_last] = 0;
        c.gps_extreme[c.gps_last] = 0;
      } else {  // switch to another sequence
        c.gps_last = (last + multi - 1) & 3;
        continue;
      }
    } else {
      auto multi = static_cast<std::int32_t>(g.dec.decode_symbol(c.gps_multi));
      if (multi == 1) {
        c.gps_times[last] = add64(c.gps_times[last], c.ic_gps.decompress(g.dec, c.gps_diffs[last], 1));
        c.gps_extreme[last] = 0;
      } else if (multi < kGpsMultiCodeFull14) {
        std::int32_t diff;
        if (multi == 0) {
          diff = c.ic_gps.decompress(g.dec, 0, 7);
          if (++c.gps_extreme[last] > 3) {
            c.gps_diffs[last] = diff;
            c.gps_extreme[last] = 0;
          }
        } else if (multi < kGpsMulti) {
          diff = c.ic_gps.decompress(g.dec, mul32(multi, c.gps_diffs[last]), multi < 10 ? 2 : 3);
        } else if (multi == kGpsMulti) {
          diff = c.ic_gps.decompress(g.dec, mul32(kGpsMulti, c.gps_diffs[last]), 4);
          if (++c.gps_extreme[last] > 3) {
            c.gps_diffs[last] = diff;
            c.gps_extreme[last] = 0;
          }
        } else {
          multi = kGpsMulti - multi;
          if (multi > kGpsMultiMinus) {
            diff = c.ic_gps.decompress(g.dec, mul32(multi, c.gps_diffs[last]), 5);
          } else {
            diff = c.ic_gps.decompress(g.dec, mul32(kGpsMultiMinus, c.gps_diffs[last]), 6);
            if (++c.gps_extreme[last] > 3) {
              c.gps_diffs[last] = diff;
              c.gps_extreme[last] = 0;
            }
          }
        }
        c.gps_times[last] = add64(c.gps_times[last], diff);
      } else if (multi == kGpsMultiCodeFull14) {
        c.gps_next = (c.gps_next + 1) & 3;
        const std::int32_t high = c.ic_gps.decompress(g.dec, static_cast<std::int32_t>(c.gps_times[last] >> 32), 8);
        c.gps_times[c.gps_next] = static_cast<std::int64_t>(
            (static_cast<std::uint64_t>(static_cast<std::uint32_t>(high)) << 32) | g.dec.read_int());
        c.gps_last = c.gps_next;
        c.gps_diffs[c.gps_last] = 0;
        c.gps_extreme[c.gps_last] = 0;
      } else {
        c.gps_last = (last + multi - kGpsMultiCodeFull14) & 3;
        continue;
      }
    }
    return;
  }
  throw DataError{"GPS time sequence switches loop"};
}

int Point14V3::decode(std::uint8_t* out) {
  ArithmeticDecoder& xy = layers[0].dec;
  Context* ctx = contexts_[current_].get();
  bool switched = false;
  // Last point's return context: single (3) / first (1) / last (2) / intermediate (0), +4 if
  // its GPS time changed.
  {
    const Point& lp = ctx->last;
    const int lr = lp.returns & 15, ln = lp.returns >> 4;
    const int lpr = (lr == 1 ? 1 : 0) + (lr >= ln ? 2 : 0) + (lp.gps_changed ? 4 : 0);
    const std::uint32_t changed = xy.decode_symbol(ctx->changed_values[lpr]);
    if (changed & (1u << 6)) {  // scanner channel changed
      const std::uint32_t diff = xy.decode_symbol(ctx->scanner_channel);
      const int channel = (current_ + static_cast<int>(diff) + 1) % 4;
      if (!contexts_[channel]) {
        contexts_[channel] = std::make_unique<Context>();
        contexts_[channel]->init_from(ctx->last);
      }
      current_ = channel;
      switched = true;
      ctx = contexts_[current_].get();
      ctx->last.flags = static_cast<std::uint8_t>((ctx->last.flags & ~0x30) | (channel << 4));
    }
    Context& c = *ctx;
    Point& p = c.last;
    const bool source_changed = changed & (1u << 5);
    const bool gps_changed = changed & (1u << 4);
    const bool angle_changed = changed & (1u << 3);

    const int last_n = p.returns >> 4, last_r = p.returns & 15;
    const int n = (changed & (1u << 2)) ? static_cast<int>(xy.decode_symbol(c.number_of_returns[last_n].get(16))) : last_n;
    int r;
    switch (changed & 3) {
      case 0: r = last_r; break;
      case 1: r = (last_r + 1) % 16; break;
      case 2: r = (last_r + 15) % 16; break;
      default:
        if (gps_changed) r = static_cast<int>(xy.decode_symbol(c.return_number[last_r].get(16)));
        else r = (last_r + static_cast<int>(xy.decode_symbol(c.return_number_gps_same)) + 2) % 16;
    }
    p.returns = static_cast<std::uint8_t>((n << 4) | r);
    const int m = kNumberReturnMap6Ctx[n][r];
    const int l = kNumberReturnLevel8Ctx[n][r];
    const std::uint32_t cpr = (r == 1 ? 2u : 0u) + (r >= n ? 1u : 0u);
    const std::uint32_t single = n == 1 ? 1u : 0u;

    const int idx = (m << 1) | (gps_changed ? 1 : 0);
    std::int32_t diff = c.ic_dx.decompress(xy, c.last_x_diff[idx].get(), single);
    p.x = add32(p.x, diff);
    c.last_x_diff[idx].add(diff);
    std::uint32_t k_bits = c.ic_dx.k();
    diff = c.ic_dy.decompress(xy, c.last_y_diff[idx].get(), single + (k_bits < 20 ? zero_bit0(k_bits) : 20));
    p.y = add32(p.y, diff);
    c.last_y_diff[idx].add(diff);

    if (layers[1].active) {
      k_bits = (c.ic_dx.k() + c.ic_dy.k()) / 2;
      p.z = c.ic_z.decompress(layers[1].dec, c.last_z[l], single + (k_bits < 18 ? zero_bit0(k_bits) : 18));
      c.last_z[l] = p.z;
    }
    if (layers[2].active) {
      const int ccc = ((p.classification & 0x1F) << 1) + (cpr == 3 ? 1 : 0);
      p.classification = static_cast<std::uint8_t>(layers[2].dec.decode_symbol(c.classification[ccc].get(256)));
    }
    if (layers[3].active) {
      const int last_flags = (((p.flags >> 7) & 1) << 5) | (((p.flags >> 6) & 1) << 4) | (p.flags & 0x0F);
      const std::uint32_t f = layers[3].dec.decode_symbol(c.flags[last_flags].get(64));
      p.flags = static_cast<std::uint8_t>((((f >> 5) & 1) << 7) | (((f >> 4) & 1) << 6) | (p.flags & 0x30) | (f & 0x0F));
    }
    if (layers[4].active) {
      const std::uint32_t i = (cpr << 1) | (gps_changed ? 1u : 0u);
      p.intensity = static_cast<std::uint16_t>(c.ic_intensity.decompress(layers[4].dec, c.last_intensity[i], cpr));
      c.last_intensity[i] = p.intensity;
    }
    if (layers[5].active && angle_changed) {
      p.scan_angle = static_cast<std::int16_t>(c.ic_scan_angle.decompress(
          layers[5].dec, static_cast<std::uint16_t>(p.scan_angle), gps_changed ? 1 : 0));
    }
    if (layers[6].active) {
      p.user_data = static_cast<std::uint8_t>(layers[6].dec.decode_symbol(c.user_data[p.user_data / 4].get(256)));
    }
    if (layers[7].active && source_changed) {
      p.source_id = static_cast<std::uint16_t>(c.ic_source_id.decompress(layers[7].dec, p.source_id, 0));
    }
    if (layers[8].active && gps_changed) {
      read_gps(c);
      p.gps = c.gps_times[c.gps_last];
    }
    p.gps_changed = gps_changed;
  }
  const Point& p = ctx->last;
  const int context = switched ? current_ : 0;
  store(out, p.x);
  store(out + 4, p.y);
  store(out + 8, p.z);
  store(out + 12, p.intensity);
  out[14] = p.returns;
  out[15] = p.flags;
  out[16] = p.classification;
  out[17] = p.user_data;
  store(out + 18, p.scan_angle);
  store(out + 20, p.source_id);
  store(out + 22, p.gps);
  return context;
}

}  // namespace treerecon::io::laz
