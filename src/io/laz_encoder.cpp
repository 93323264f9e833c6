// LAZ encoding: arithmetic encoder, integer compressor and the item encoders, each the exact
// mirror of its decoder in laz_codec.h / laz_items.cpp (after laz-rs encoders.rs,
// compressors.rs and the las/*.rs compressors; MIT/Apache-2.0).
#include "io/laz_encoder.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <memory>

#include "io/laz_decoder.h"
#include "io/laz_items.h"
#include "treerecon/core/error.h"

namespace treerecon::io {

namespace {

using laz::BitModel;
using laz::kBmLengthShift;
using laz::kDmLengthShift;
using laz::kMinLength;
using laz::load;
using laz::store;
using laz::SymbolModel;

class ArithmeticEncoder {
 public:
  std::vector<std::uint8_t> out;

  void encode_bit(BitModel& m, std::uint32_t sym) {
    const std::uint32_t x = m.bit_0_prob * (length_ >> kBmLengthShift);
    if (sym == 0) {
      length_ = x;
      ++m.bit_0_count;
    } else {
      add_base(x);
      length_ -= x;
    }
    if (length_ < kMinLength) renorm();
    if (--m.bits_until_update == 0) m.update();
  }

  void encode_symbol(SymbolModel& m, std::uint32_t sym) {
    std::uint32_t x;
    if (sym == m.last_symbol_) {
      x = m.distribution_[sym] * (length_ >> kDmLengthShift);
      add_base(x);
      length_ -= x;
    } else {
      length_ >>= kDmLengthShift;
      x = m.distribution_[sym] * length_;
      add_base(x);
      length_ = m.distribution_[sym + 1] * length_ - x;
    }
    if (length_ < kMinLength) renorm();
    ++m.symbol_count_[sym];
    if (--m.symbols_until_update_ == 0) m.update();
  }

  void write_bits(std::uint32_t bits, std::uint32_t sym) {
    if (bits > 19) {
      write_short(sym & 0xFFFF);
      sym >>= 16;
      bits -= 16;
    }
    length_ >>= bits;
    add_base(sym * length_);
    if (length_ < kMinLength) renorm();
  }
  void write_short(std::uint32_t sym) {
    length_ >>= 16;
    add_base(sym * length_);
    if (length_ < kMinLength) renorm();
  }
  void write_int(std::uint32_t sym) {
    write_short(sym & 0xFFFF);
    write_short(sym >> 16);
  }

  // Final bytes, so that the decoder's reads stay inside what is written.
  void done() {
    bool another_byte = true;
    if (length_ > 2 * kMinLength) {
      add_base(kMinLength);
      length_ = kMinLength >> 1;
    } else {
      add_base(kMinLength >> 1);
      length_ = kMinLength >> 9;
      another_byte = false;
    }
    renorm();
    out.push_back(0);
    out.push_back(0);
    if (another_byte) out.push_back(0);
  }

 private:
  void add_base(std::uint32_t x) {
    const std::uint32_t before = base_;
    base_ += x;
    if (before > base_) {  // carry into the bytes already written
      std::size_t i = out.size();
      while (i > 0 && out[i - 1] == 0xFF) out[--i] = 0;
      if (i > 0) ++out[i - 1];
    }
  }
  void renorm() {
    do {
      out.push_back(static_cast<std::uint8_t>(base_ >> 24));
      base_ <<= 8;
      length_ <<= 8;
    } while (length_ < kMinLength);
  }
  std::uint32_t base_ = 0, length_ = laz::kMaxLength;
};

class IntegerCompressor {
 public:
  IntegerCompressor(std::uint32_t bits, std::uint32_t contexts, std::uint32_t bits_high = 8) : bits_high_(bits_high) {
    if (bits != 0 && bits < 32) {
      corr_bits_ = bits;
      corr_range_ = 1u << bits;
      corr_min_ = -static_cast<std::int32_t>(corr_range_ / 2);
      corr_max_ = corr_min_ + static_cast<std::int32_t>(corr_range_ - 1);
    } else {
      corr_bits_ = 32;
      corr_range_ = 0;
      corr_min_ = INT32_MIN;
      corr_max_ = INT32_MAX;
    }
    bits_models_ = std::vector<laz::LazyModel>(contexts);
    corrector_ = std::vector<laz::LazyModel>(corr_bits_);
  }

  void compress(ArithmeticEncoder& enc, std::int32_t pred, std::int32_t real, std::uint32_t context) {
    std::int32_t c = static_cast<std::int32_t>(static_cast<std::uint32_t>(real) - static_cast<std::uint32_t>(pred));
    if (corr_range_ != 0) {
      if (c < corr_min_) c += static_cast<std::int32_t>(corr_range_);
      else if (c > corr_max_) c -= static_cast<std::int32_t>(corr_range_);
    }
    std::uint32_t c1 = c <= 0 ? static_cast<std::uint32_t>(0) - static_cast<std::uint32_t>(c) : static_cast<std::uint32_t>(c) - 1;
    k_ = 0;
    while (c1 != 0) {
      c1 >>= 1;
      ++k_;
    }
    enc.encode_symbol(bits_models_[context].get(corr_bits_ + 1), k_);
    if (k_ != 0) {
      if (k_ < 32) {
        std::uint32_t cu = c >= 0 ? static_cast<std::uint32_t>(c) - 1 : static_cast<std::uint32_t>(c) + ((1u << k_) - 1);
        SymbolModel& m = corrector_[k_ - 1].get(k_ <= bits_high_ ? 1u << k_ : 1u << bits_high_);
        if (k_ <= bits_high_) {
          enc.encode_symbol(m, cu);
        } else {
          const std::uint32_t k1 = k_ - bits_high_;
          const std::uint32_t low = cu & ((1u << k1) - 1);
          enc.encode_symbol(m, cu >> k1);
          enc.write_bits(k1, low);
        }
      }
    } else {
      enc.encode_bit(corrector0_, static_cast<std::uint32_t>(c));
    }
  }
  std::uint32_t k() const { return k_; }

 private:
  std::uint32_t bits_high_, corr_bits_ = 0, corr_range_ = 0;
  std::int32_t corr_min_ = 0, corr_max_ = 0;
  std::uint32_t k_ = 0;
  std::vector<laz::LazyModel> bits_models_;
  BitModel corrector0_;
  std::vector<laz::LazyModel> corrector_;
};

constexpr std::int32_t kGpsMulti = 500;
constexpr std::int32_t kGpsMultiMinus = -10;
constexpr std::int32_t kGpsMultiUnchanged = kGpsMulti - kGpsMultiMinus + 1;
constexpr std::int32_t kGpsMultiCodeFull = kGpsMulti - kGpsMultiMinus + 2;
constexpr std::int32_t kGpsMultiCodeFull14 = kGpsMulti - kGpsMultiMinus + 1;

inline std::uint32_t zero_bit0(std::uint32_t n) { return n & 0xFFFFFFFEu; }
inline std::uint8_t clamp_u8(int v) { return static_cast<std::uint8_t>(std::clamp(v, 0, 255)); }
inline std::int32_t mul32(std::int32_t a, std::int32_t b) {
  return static_cast<std::int32_t>(static_cast<std::uint32_t>(a) * static_cast<std::uint32_t>(b));
}
inline std::int32_t sub32(std::int32_t a, std::int32_t b) {
  return static_cast<std::int32_t>(static_cast<std::uint32_t>(a) - static_cast<std::uint32_t>(b));
}
inline bool fits32(std::int64_t a, std::int64_t b, std::int32_t* d) {
  const auto d64 = static_cast<std::int64_t>(static_cast<std::uint64_t>(a) - static_cast<std::uint64_t>(b));
  *d = static_cast<std::int32_t>(d64);
  return d64 == *d;
}
// LASzip's I32_QUANTIZE of a float multiplier, clamped first so the cast is defined (the
// clamp changes no branch: only values near 1, 10, 500 and -10 matter).
inline std::int32_t quantize(float f) {
  f = std::clamp(f, -1.0e6f, 1.0e6f);
  return f >= 0 ? static_cast<std::int32_t>(f + 0.5f) : static_cast<std::int32_t>(f - 0.5f);
}

// GPS time sequences shared by the v2 and v14 coders.
struct GpsState {
  int last = 0, next = 0;
  std::int64_t times[4] = {};
  std::int32_t diffs[4] = {};
  std::int32_t extreme[4] = {};
  void bump_extreme(std::int32_t d) {
    if (++extreme[last] > 3) {
      diffs[last] = d;
      extreme[last] = 0;
    }
  }
};

// Codes the difference d (multiplier multi of the last difference), shared by v2 and v14.
void encode_multi(ArithmeticEncoder& enc, SymbolModel& multi_model, IntegerCompressor& ic, GpsState& s, std::int32_t d) {
  const std::int32_t multi = quantize(static_cast<float>(d) / static_cast<float>(s.diffs[s.last]));
  if (multi == 1) {
    enc.encode_symbol(multi_model, 1);
    ic.compress(enc, s.diffs[s.last], d, 1);
    s.extreme[s.last] = 0;
  } else if (multi > 0) {
    if (multi < kGpsMulti) {
      enc.encode_symbol(multi_model, static_cast<std::uint32_t>(multi));
      ic.compress(enc, mul32(multi, s.diffs[s.last]), d, multi < 10 ? 2 : 3);
    } else {
      enc.encode_symbol(multi_model, kGpsMulti);
      ic.compress(enc, mul32(kGpsMulti, s.diffs[s.last]), d, 4);
      s.bump_extreme(d);
    }
  } else if (multi < 0) {
    if (multi > kGpsMultiMinus) {
      enc.encode_symbol(multi_model, static_cast<std::uint32_t>(kGpsMulti - multi));
      ic.compress(enc, mul32(multi, s.diffs[s.last]), d, 5);
    } else {
      enc.encode_symbol(multi_model, static_cast<std::uint32_t>(kGpsMulti - kGpsMultiMinus));
      ic.compress(enc, mul32(kGpsMultiMinus, s.diffs[s.last]), d, 6);
      s.bump_extreme(d);
    }
  } else {
    enc.encode_symbol(multi_model, 0);
    ic.compress(enc, 0, d, 7);
    s.bump_extreme(d);
  }
}

void encode_new_sequence(ArithmeticEncoder& enc, IntegerCompressor& ic, GpsState& s, std::int64_t t) {
  ic.compress(enc, static_cast<std::int32_t>(s.times[s.last] >> 32), static_cast<std::int32_t>(t >> 32), 8);
  enc.write_int(static_cast<std::uint32_t>(t));
  s.next = (s.next + 1) & 3;
  s.last = s.next;
  s.diffs[s.last] = 0;
  s.extreme[s.last] = 0;
}

// ---------------------------------------------------------------- pointwise items

class Point10Enc {
 public:
  void first(const std::uint8_t* r) { std::memcpy(last_, r, 20); }
  void encode(ArithmeticEncoder& enc, const std::uint8_t* cur) {
    const std::uint8_t bits = cur[14];
    const int r = bits & 7, n = (bits >> 3) & 7;
    const int m = laz::kNumberReturnMap[n][r], l = laz::kNumberReturnLevel[n][r];
    const auto intensity = load<std::uint16_t>(cur + 12);
    const auto source = load<std::uint16_t>(cur + 18), last_source = load<std::uint16_t>(last_ + 18);
    const std::uint32_t changed = (bits != last_[14] ? 32u : 0u) | (intensity != last_intensity_[m] ? 16u : 0u) |
                                  (cur[15] != last_[15] ? 8u : 0u) | (cur[16] != last_[16] ? 4u : 0u) |
                                  (cur[17] != last_[17] ? 2u : 0u) | (source != last_source ? 1u : 0u);
    enc.encode_symbol(changed_, changed);
    if (changed & 32) enc.encode_symbol(bit_byte_[last_[14]].get(256), bits);
    if (changed & 16) {
      ic_intensity_.compress(enc, last_intensity_[m], intensity, m < 3 ? static_cast<std::uint32_t>(m) : 3u);
      last_intensity_[m] = intensity;
    }
    if (changed & 8) enc.encode_symbol(class_[last_[15]].get(256), cur[15]);
    if (changed & 4) enc.encode_symbol(angle_[(bits >> 6) & 1].get(256), static_cast<std::uint8_t>(cur[16] - last_[16]));
    if (changed & 2) enc.encode_symbol(user_[last_[17]].get(256), cur[17]);
    if (changed & 1) ic_source_.compress(enc, last_source, source, 0);
    const std::uint32_t single = n == 1 ? 1u : 0u;
    std::int32_t diff = sub32(load<std::int32_t>(cur), load<std::int32_t>(last_));
    ic_dx_.compress(enc, last_x_[m].get(), diff, single);
    last_x_[m].add(diff);
    std::uint32_t k_bits = ic_dx_.k();
    diff = sub32(load<std::int32_t>(cur + 4), load<std::int32_t>(last_ + 4));
    ic_dy_.compress(enc, last_y_[m].get(), diff, single + (k_bits < 20 ? zero_bit0(k_bits) : 20));
    last_y_[m].add(diff);
    k_bits = (ic_dx_.k() + ic_dy_.k()) / 2;
    ic_z_.compress(enc, last_height_[l], load<std::int32_t>(cur + 8), single + (k_bits < 18 ? zero_bit0(k_bits) : 18));
    last_height_[l] = load<std::int32_t>(cur + 8);
    std::memcpy(last_, cur, 20);
  }

 private:
  std::uint8_t last_[20] = {};
  std::uint16_t last_intensity_[16] = {};
  laz::Median5 last_x_[16], last_y_[16];
  std::int32_t last_height_[8] = {};
  SymbolModel changed_{64};
  laz::LazyModel bit_byte_[256], class_[256], user_[256], angle_[2];
  IntegerCompressor ic_intensity_{16, 4}, ic_source_{16, 1}, ic_dx_{32, 2}, ic_dy_{32, 22}, ic_z_{32, 20};
};

class GpsEnc {
 public:
  void first(const std::uint8_t* r) { s_.times[0] = load<std::int64_t>(r); }
  void encode(ArithmeticEncoder& enc, const std::uint8_t* cur) {
    const auto t = load<std::int64_t>(cur);
    for (;;) {
      std::int32_t d;
      if (s_.diffs[s_.last] == 0) {
        if (t == s_.times[s_.last]) {
          enc.encode_symbol(zero_, 0);
          return;
        }
        if (fits32(t, s_.times[s_.last], &d)) {
          enc.encode_symbol(zero_, 1);
          ic_.compress(enc, 0, d, 0);
          s_.diffs[s_.last] = d;
          s_.extreme[s_.last] = 0;
        } else {
          if (switch_to_other(enc, zero_, t, 2)) continue;
          enc.encode_symbol(zero_, 2);
          encode_new_sequence(enc, ic_, s_, t);
        }
      } else {
        if (t == s_.times[s_.last]) {
          enc.encode_symbol(multi_, kGpsMultiUnchanged);
          return;
        }
        if (fits32(t, s_.times[s_.last], &d)) {
          encode_multi(enc, multi_, ic_, s_, d);
        } else {
          if (switch_to_other(enc, multi_, t, kGpsMultiCodeFull)) continue;
          enc.encode_symbol(multi_, kGpsMultiCodeFull);
          encode_new_sequence(enc, ic_, s_, t);
        }
      }
      s_.times[s_.last] = t;
      return;
    }
  }

 private:
  bool switch_to_other(ArithmeticEncoder& enc, SymbolModel& m, std::int64_t t, std::int32_t base) {
    for (int i = 1; i < 4; ++i) {
      std::int32_t d;
      if (fits32(t, s_.times[(s_.last + i) & 3], &d)) {
        enc.encode_symbol(m, static_cast<std::uint32_t>(base + i));
        s_.last = (s_.last + i) & 3;
        return true;
      }
    }
    return false;
  }
  GpsState s_;
  SymbolModel multi_{516}, zero_{6};
  IntegerCompressor ic_{32, 9};
};

laz::Rgb load_rgb(const std::uint8_t* p) { return {load<std::uint16_t>(p), load<std::uint16_t>(p + 2), load<std::uint16_t>(p + 4)}; }
bool same(const laz::Rgb& a, const laz::Rgb& b) { return a.r == b.r && a.g == b.g && a.b == b.b; }

void encode_rgb(ArithmeticEncoder& enc, laz::RgbModels& m, const laz::Rgb& cur, const laz::Rgb& last) {
  auto lo = [](std::uint16_t c) { return static_cast<int>(c & 0xFF); };
  auto hi = [](std::uint16_t c) { return static_cast<int>(c >> 8); };
  const std::uint32_t sym = (lo(last.r) != lo(cur.r) ? 1u : 0u) | (hi(last.r) != hi(cur.r) ? 2u : 0u) |
                            (lo(last.g) != lo(cur.g) ? 4u : 0u) | (hi(last.g) != hi(cur.g) ? 8u : 0u) |
                            (lo(last.b) != lo(cur.b) ? 16u : 0u) | (hi(last.b) != hi(cur.b) ? 32u : 0u) |
                            (cur.r != cur.g || cur.r != cur.b ? 64u : 0u);
  enc.encode_symbol(m.used, sym);
  int diff_l = 0, diff_h = 0;
  if (sym & 1) {
    diff_l = lo(cur.r) - lo(last.r);
    enc.encode_symbol(m.bytes[0], static_cast<std::uint8_t>(diff_l));
  }
  if (sym & 2) {
    diff_h = hi(cur.r) - hi(last.r);
    enc.encode_symbol(m.bytes[1], static_cast<std::uint8_t>(diff_h));
  }
  if (sym & 64) {
    if (sym & 4) enc.encode_symbol(m.bytes[2], static_cast<std::uint8_t>(lo(cur.g) - clamp_u8(diff_l + lo(last.g))));
    if (sym & 16) {
      diff_l = (diff_l + lo(cur.g) - lo(last.g)) / 2;
      enc.encode_symbol(m.bytes[4], static_cast<std::uint8_t>(lo(cur.b) - clamp_u8(diff_l + lo(last.b))));
    }
    if (sym & 8) enc.encode_symbol(m.bytes[3], static_cast<std::uint8_t>(hi(cur.g) - clamp_u8(diff_h + hi(last.g))));
    if (sym & 32) {
      diff_h = (diff_h + hi(cur.g) - hi(last.g)) / 2;
      enc.encode_symbol(m.bytes[5], static_cast<std::uint8_t>(hi(cur.b) - clamp_u8(diff_h + hi(last.b))));
    }
  }
}

class RgbEnc {
 public:
  void first(const std::uint8_t* r) { last_ = load_rgb(r); }
  void encode(ArithmeticEncoder& enc, const std::uint8_t* cur) {
    const laz::Rgb c = load_rgb(cur);
    encode_rgb(enc, models_, c, last_);
    last_ = c;
  }

 private:
  laz::Rgb last_;
  laz::RgbModels models_;
};

class BytesEnc {
 public:
  explicit BytesEnc(std::size_t n) : last_(n), models_(n) {}
  void first(const std::uint8_t* r) { std::memcpy(last_.data(), r, last_.size()); }
  void encode(ArithmeticEncoder& enc, const std::uint8_t* cur) {
    for (std::size_t i = 0; i < last_.size(); ++i) {
      enc.encode_symbol(models_[i].get(256), static_cast<std::uint8_t>(cur[i] - last_[i]));
      last_[i] = cur[i];
    }
  }

 private:
  std::vector<std::uint8_t> last_;
  std::vector<laz::LazyModel> models_;
};

// ---------------------------------------------------------------- layered items

struct LayerEnc {
  ArithmeticEncoder enc;
  bool changed = false;
  std::vector<std::uint8_t> bytes() {
    if (!changed) return {};
    enc.done();
    return enc.out;
  }
};

class Point14Enc {
 public:
  static constexpr int kLayers = 9;
  LayerEnc layers[kLayers];

  int first(const std::uint8_t* r) {
    const P p = P::from_bytes(r);
    current_ = (p.flags >> 4) & 3;
    ctx_[current_] = std::make_unique<Ctx>();
    ctx_[current_]->init_from(p);
    return current_;
  }

  int encode(const std::uint8_t* raw) {
    const P cur = P::from_bytes(raw);
    Ctx* old = ctx_[current_].get();
    const P& lp0 = old->last;
    const int lr0 = lp0.returns & 15, ln0 = lp0.returns >> 4;
    const int lpr = (lr0 == 1 ? 1 : 0) + (lr0 >= ln0 ? 2 : 0) + (lp0.gps_changed ? 4 : 0);
    const int channel = (cur.flags >> 4) & 3;
    Ctx* c = old;
    if (channel != current_) {
      if (!ctx_[channel]) {
        ctx_[channel] = std::make_unique<Ctx>();
        ctx_[channel]->init_from(old->last);
      }
      c = ctx_[channel].get();
    }
    P& p = c->last;
    const int last_n = p.returns >> 4, last_r = p.returns & 15;
    const int n = cur.returns >> 4, r = cur.returns & 15;
    const bool gps_changed = cur.gps != p.gps;
    std::uint32_t changed = (channel != current_ ? 64u : 0u) | (cur.source_id != p.source_id ? 32u : 0u) | (gps_changed ? 16u : 0u) |
                            (cur.scan_angle != p.scan_angle ? 8u : 0u) | (n != last_n ? 4u : 0u);
    if (r == last_r) changed |= 0;
    else if (r == (last_r + 1) % 16) changed |= 1;
    else if (r == (last_r + 15) % 16) changed |= 2;
    else changed |= 3;
    ArithmeticEncoder& xy = layers[0].enc;
    layers[0].changed = true;
    xy.encode_symbol(old->changed_values[lpr], changed);
    if (changed & 64) {
      xy.encode_symbol(old->scanner_channel, static_cast<std::uint32_t>((channel - current_ - 1 + 8) % 4));
      current_ = channel;
      p.flags = static_cast<std::uint8_t>((p.flags & ~0x30) | (channel << 4));
    }
    if (changed & 4) xy.encode_symbol(c->number_of_returns[last_n].get(16), static_cast<std::uint32_t>(n));
    if ((changed & 3) == 3) {
      if (gps_changed) xy.encode_symbol(c->return_number[last_r].get(16), static_cast<std::uint32_t>(r));
      else xy.encode_symbol(c->return_number_gps_same, static_cast<std::uint32_t>((r - last_r - 2 + 32) % 16));
    }
    const int m = laz::kNumberReturnMap6Ctx[n][r], l = laz::kNumberReturnLevel8Ctx[n][r];
    const std::uint32_t cpr = (r == 1 ? 2u : 0u) + (r >= n ? 1u : 0u);
    const std::uint32_t single = n == 1 ? 1u : 0u;
    const int idx = (m << 1) | (gps_changed ? 1 : 0);
    std::int32_t diff = sub32(cur.x, p.x);
    c->ic_dx.compress(xy, c->last_x_diff[idx].get(), diff, single);
    c->last_x_diff[idx].add(diff);
    std::uint32_t k_bits = c->ic_dx.k();
    diff = sub32(cur.y, p.y);
    c->ic_dy.compress(xy, c->last_y_diff[idx].get(), diff, single + (k_bits < 20 ? zero_bit0(k_bits) : 20));
    c->last_y_diff[idx].add(diff);
    k_bits = (c->ic_dx.k() + c->ic_dy.k()) / 2;
    c->ic_z.compress(layers[1].enc, c->last_z[l], cur.z, single + (k_bits < 18 ? zero_bit0(k_bits) : 18));
    c->last_z[l] = cur.z;
    layers[1].changed |= cur.z != p.z;
    const int ccc = ((p.classification & 0x1F) << 1) + (cpr == 3 ? 1 : 0);
    layers[2].enc.encode_symbol(c->classification[ccc].get(256), cur.classification);
    layers[2].changed |= cur.classification != p.classification;
    const int last_flags = (((p.flags >> 7) & 1) << 5) | (((p.flags >> 6) & 1) << 4) | (p.flags & 0x0F);
    const int flags = (((cur.flags >> 7) & 1) << 5) | (((cur.flags >> 6) & 1) << 4) | (cur.flags & 0x0F);
    layers[3].enc.encode_symbol(c->flags[last_flags].get(64), static_cast<std::uint32_t>(flags));
    layers[3].changed |= flags != last_flags;
    const std::uint32_t ii = (cpr << 1) | (gps_changed ? 1u : 0u);
    c->ic_intensity.compress(layers[4].enc, c->last_intensity[ii], cur.intensity, cpr);
    c->last_intensity[ii] = cur.intensity;
    layers[4].changed |= cur.intensity != p.intensity;
    if (changed & 8) {
      c->ic_angle.compress(layers[5].enc, static_cast<std::uint16_t>(p.scan_angle), static_cast<std::uint16_t>(cur.scan_angle),
                           gps_changed ? 1 : 0);
      layers[5].changed = true;
    }
    layers[6].enc.encode_symbol(c->user_data[p.user_data / 4].get(256), cur.user_data);
    layers[6].changed |= cur.user_data != p.user_data;
    if (changed & 32) {
      c->ic_source.compress(layers[7].enc, p.source_id, cur.source_id, 0);
      layers[7].changed = true;
    }
    if (gps_changed) {
      write_gps(*c, cur.gps);
      layers[8].changed = true;
    }
    p = cur;
    p.gps_changed = gps_changed;
    return (changed & 64) ? current_ : 0;  // as Point14V3::decode
  }

 private:
  using P = laz::Point14Fields;
  struct Ctx {
    P last;
    std::uint16_t last_intensity[8] = {};
    laz::Median5 last_x_diff[12], last_y_diff[12];
    std::int32_t last_z[8] = {};
    SymbolModel changed_values[8] = {SymbolModel(128), SymbolModel(128), SymbolModel(128), SymbolModel(128),
                                     SymbolModel(128), SymbolModel(128), SymbolModel(128), SymbolModel(128)};
    SymbolModel scanner_channel{3};
    laz::LazyModel number_of_returns[16], return_number[16];
    SymbolModel return_number_gps_same{13};
    laz::LazyModel classification[64], flags[64], user_data[64];
    SymbolModel gps_multi{515}, gps_no_diff{5};
    IntegerCompressor ic_dx{32, 2}, ic_dy{32, 22}, ic_z{32, 20}, ic_intensity{16, 4}, ic_angle{16, 2}, ic_source{16, 1},
        ic_gps{32, 9};
    GpsState gps;
    void init_from(const P& p) {
      last = p;
      last.gps_changed = false;
      std::fill(std::begin(last_intensity), std::end(last_intensity), p.intensity);
      std::fill(std::begin(last_z), std::end(last_z), p.z);
      gps.times[0] = p.gps;
    }
  };
  void write_gps(Ctx& c, std::int64_t t) {
    ArithmeticEncoder& enc = layers[8].enc;
    GpsState& s = c.gps;
    for (;;) {
      std::int32_t d;
      if (s.diffs[s.last] == 0) {
        if (fits32(t, s.times[s.last], &d)) {
          enc.encode_symbol(c.gps_no_diff, 0);
          c.ic_gps.compress(enc, 0, d, 0);
          s.diffs[s.last] = d;
          s.extreme[s.last] = 0;
        } else {
          bool switched = false;
          for (int i = 1; i < 4 && !switched; ++i) {
            if (fits32(t, s.times[(s.last + i) & 3], &d)) {
              enc.encode_symbol(c.gps_no_diff, static_cast<std::uint32_t>(i + 1));
              s.last = (s.last + i) & 3;
              switched = true;
            }
          }
          if (switched) continue;
          enc.encode_symbol(c.gps_no_diff, 1);
          encode_new_sequence(enc, c.ic_gps, s, t);
        }
      } else {
        if (fits32(t, s.times[s.last], &d)) {
          encode_multi(enc, c.gps_multi, c.ic_gps, s, d);
        } else {
          bool switched = false;
          for (int i = 1; i < 4 && !switched; ++i) {
            if (fits32(t, s.times[(s.last + i) & 3], &d)) {
              enc.encode_symbol(c.gps_multi, static_cast<std::uint32_t>(kGpsMultiCodeFull14 + i));
              s.last = (s.last + i) & 3;
              switched = true;
            }
          }
          if (switched) continue;
          enc.encode_symbol(c.gps_multi, kGpsMultiCodeFull14);
          encode_new_sequence(enc, c.ic_gps, s, t);
        }
      }
      s.times[s.last] = t;
      return;
    }
  }
  std::unique_ptr<Ctx> ctx_[4];
  int current_ = 0;
};

class Rgb14Enc {
 public:
  LayerEnc layer;
  void first(const std::uint8_t* r, int context) {
    last_[context] = load_rgb(r);
    models_[context] = std::make_unique<laz::RgbModels>();
    last_context_ = context;
  }
  void encode(const std::uint8_t* raw, int context) {
    const laz::Rgb cur = load_rgb(raw);
    laz::Rgb* last = &last_[last_context_];  // the same context switch as RgbV3::decode
    if (last_context_ != context) {
      last_context_ = context;
      if (!models_[context]) {
        models_[context] = std::make_unique<laz::RgbModels>();
        last_[context] = *last;
        last = &last_[context];
      }
    }
    if (!same(*last, cur)) layer.changed = true;
    encode_rgb(layer.enc, *models_[last_context_], cur, *last);
    *last = cur;
  }

 private:
  std::unique_ptr<laz::RgbModels> models_[4];
  laz::Rgb last_[4];
  int last_context_ = 0;
};

class Nir14Enc {
 public:
  LayerEnc layer;
  void first(const std::uint8_t* r, int context) {
    last_[context] = load<std::uint16_t>(r);
    models_[context] = std::make_unique<Models>();
    last_context_ = context;
  }
  void encode(const std::uint8_t* raw, int context) {
    const auto cur = load<std::uint16_t>(raw);
    std::uint16_t* last = &last_[last_context_];
    if (last_context_ != context) {
      last_context_ = context;
      if (!models_[context]) {
        models_[context] = std::make_unique<Models>();
        last_[context] = *last;
        last = &last_[context];
      }
    }
    Models& m = *models_[last_context_];
    const std::uint32_t sym = ((cur & 0xFF) != (*last & 0xFF) ? 1u : 0u) | ((cur >> 8) != (*last >> 8) ? 2u : 0u);
    layer.enc.encode_symbol(m.used, sym);
    if (sym & 1) layer.enc.encode_symbol(m.low, static_cast<std::uint8_t>((cur & 0xFF) - (*last & 0xFF)));
    if (sym & 2) layer.enc.encode_symbol(m.high, static_cast<std::uint8_t>((cur >> 8) - (*last >> 8)));
    if (sym != 0) layer.changed = true;
    *last = cur;
  }

 private:
  struct Models {
    SymbolModel used{4}, low{256}, high{256};
  };
  std::unique_ptr<Models> models_[4];
  std::uint16_t last_[4] = {};
  int last_context_ = 0;
};

class Bytes14Enc {
 public:
  std::vector<LayerEnc> layers;
  explicit Bytes14Enc(std::size_t n) : layers(n), n_(n) {
    for (int c = 0; c < 4; ++c) {
      models_[c] = std::vector<laz::LazyModel>(n);
      last_[c].assign(n, 0);
    }
  }
  void first(const std::uint8_t* r, int context) {
    std::memcpy(last_[context].data(), r, n_);
    used_[context] = true;
    last_context_ = context;
  }
  void encode(const std::uint8_t* raw, int context) {
    std::vector<std::uint8_t>* last = &last_[last_context_];
    if (last_context_ != context) {
      last_context_ = context;
      if (!used_[context]) {
        used_[context] = true;
        last_[context] = *last;
        last = &last_[context];
      }
    }
    for (std::size_t i = 0; i < n_; ++i) {
      const auto diff = static_cast<std::uint8_t>(raw[i] - (*last)[i]);
      layers[i].enc.encode_symbol(models_[context][i].get(256), diff);
      if (diff != 0) layers[i].changed = true;
      (*last)[i] = raw[i];
    }
  }

 private:
  std::size_t n_;
  std::vector<laz::LazyModel> models_[4];
  bool used_[4] = {};
  std::vector<std::uint8_t> last_[4];
  int last_context_ = 0;
};

void append(std::vector<std::uint8_t>& out, const void* p, std::size_t n) {
  const auto* b = static_cast<const std::uint8_t*>(p);
  out.insert(out.end(), b, b + n);
}
template <class T>
void append_le(std::vector<std::uint8_t>& out, T v) {
  append(out, &v, sizeof(T));
}

std::vector<std::uint8_t> encode_pointwise_chunk(const std::uint8_t* rec, std::size_t points, std::size_t len, int format,
                                                 std::size_t extra) {
  std::vector<std::uint8_t> out(rec, rec + len);
  const bool gps = format == 1 || format == 3, rgb = format == 2 || format == 3;
  Point10Enc p10;
  GpsEnc g;
  RgbEnc c;
  BytesEnc b(extra);
  p10.first(rec);
  std::size_t at = 20;
  if (gps) g.first(rec + at), at += 8;
  if (rgb) c.first(rec + at), at += 6;
  if (extra) b.first(rec + at);
  if (points <= 1) return out;
  ArithmeticEncoder enc;
  for (std::size_t i = 1; i < points; ++i) {
    const std::uint8_t* r = rec + i * len;
    p10.encode(enc, r);
    std::size_t a = 20;
    if (gps) g.encode(enc, r + a), a += 8;
    if (rgb) c.encode(enc, r + a), a += 6;
    if (extra) b.encode(enc, r + a);
  }
  enc.done();
  append(out, enc.out.data(), enc.out.size());
  return out;
}

std::vector<std::uint8_t> encode_layered_chunk(const std::uint8_t* rec, std::size_t points, std::size_t len, int format,
                                               std::size_t extra) {
  std::vector<std::uint8_t> out(rec, rec + len);
  const bool rgb = format >= 7, nir = format == 8;
  Point14Enc p;
  Rgb14Enc c;
  Nir14Enc ni;
  Bytes14Enc b(extra);
  const int ctx0 = p.first(rec);
  if (rgb) c.first(rec + 30, ctx0);
  if (nir) ni.first(rec + 36, ctx0);
  if (extra) b.first(rec + (nir ? 38 : rgb ? 36 : 30), ctx0);
  for (std::size_t i = 1; i < points; ++i) {
    const std::uint8_t* r = rec + i * len;
    const int ctx = p.encode(r);
    if (rgb) c.encode(r + 30, ctx);
    if (nir) ni.encode(r + 36, ctx);
    if (extra) b.encode(r + (nir ? 38 : rgb ? 36 : 30), ctx);
  }
  append_le(out, static_cast<std::uint32_t>(points));
  std::vector<std::vector<std::uint8_t>> layers;
  for (auto& l : p.layers) layers.push_back(l.bytes());
  if (rgb) layers.push_back(c.layer.bytes());
  if (nir) layers.push_back(ni.layer.bytes());
  for (auto& l : b.layers) layers.push_back(l.bytes());
  for (const auto& l : layers) append_le(out, static_cast<std::uint32_t>(l.size()));
  for (const auto& l : layers) append(out, l.data(), l.size());
  return out;
}

}  // namespace

std::vector<std::uint8_t> encode_laz(const std::uint8_t* las, std::size_t size, const std::string& source,
                                     std::uint32_t chunk_size, bool variable_chunks) {
  const LasHeader h = parse_las_header(las, size, source);
  if (h.compressed) throw InputError(source, "already compressed");
  static constexpr int kStd[11] = {20, 28, 26, 34, 0, 0, 30, 36, 38, 0, 0};
  if (h.format > 10 || kStd[h.format] == 0) throw InputError(source, "LAZ encoding supports point formats 0-3 and 6-8");
  if (chunk_size == 0) throw InputError(source, "chunk size 0");
  const bool layered = h.format >= 6;
  const std::size_t extra = h.record_length - static_cast<std::size_t>(kStd[h.format]);
  const std::uint8_t* records = las + h.point_offset;

  // The LASzip VLR.
  std::vector<std::uint16_t> items;  // type, size, version triples
  auto item = [&](int type, std::size_t sz, int version) {
    items.push_back(static_cast<std::uint16_t>(type));
    items.push_back(static_cast<std::uint16_t>(sz));
    items.push_back(static_cast<std::uint16_t>(version));
  };
  if (!layered) {
    item(6, 20, 2);
    if (h.format == 1 || h.format == 3) item(7, 8, 2);
    if (h.format == 2 || h.format == 3) item(8, 6, 2);
    if (extra) item(0, extra, 2);
  } else {
    item(10, 30, 3);
    if (h.format == 7) item(11, 6, 3);
    if (h.format == 8) item(12, 8, 3);
    if (extra) item(14, extra, 3);
  }
  std::vector<std::uint8_t> payload;
  append_le(payload, static_cast<std::uint16_t>(layered ? 3 : 2));  // compressor
  append_le(payload, static_cast<std::uint16_t>(0));                 // coder: arithmetic
  payload.push_back(3);                                               // LASzip version 3.4 r3 (the format, not the code)
  payload.push_back(4);
  append_le(payload, static_cast<std::uint16_t>(3));
  append_le(payload, static_cast<std::uint32_t>(0));  // options
  append_le(payload, variable_chunks ? 0xFFFFFFFFu : chunk_size);
  append_le(payload, static_cast<std::int64_t>(-1));  // special EVLRs: none
  append_le(payload, static_cast<std::int64_t>(-1));
  append_le(payload, static_cast<std::uint16_t>(items.size() / 3));
  for (const std::uint16_t v : items) append_le(payload, v);

  std::vector<std::uint8_t> out(las, las + h.point_offset);
  std::vector<std::uint8_t> vlr(54, 0);
  std::memcpy(vlr.data() + 2, "laszip encoded", 14);
  store(vlr.data() + 18, static_cast<std::uint16_t>(22204));
  store(vlr.data() + 20, static_cast<std::uint16_t>(payload.size()));
  std::memcpy(vlr.data() + 22, "treerecon LAZ test encoder", 26);
  append(out, vlr.data(), vlr.size());
  append(out, payload.data(), payload.size());
  out[104] = static_cast<std::uint8_t>(h.format | 0x80);
  store(out.data() + 100, static_cast<std::uint32_t>(h.vlr_count + 1));
  store(out.data() + 96, static_cast<std::uint32_t>(out.size()));

  const std::size_t table_offset_at = out.size();
  append_le(out, static_cast<std::int64_t>(0));
  std::vector<std::uint32_t> chunk_bytes, chunk_points;
  for (std::uint64_t first = 0; first < h.count;) {
    const std::uint64_t want = variable_chunks && chunk_points.size() % 2 == 0 ? chunk_size / 3 + 1 : chunk_size;
    const std::size_t n = static_cast<std::size_t>(std::min<std::uint64_t>(want, h.count - first));
    chunk_points.push_back(static_cast<std::uint32_t>(n));
    const std::uint8_t* rec = records + first * h.record_length;
    const auto chunk = layered ? encode_layered_chunk(rec, n, h.record_length, h.format, extra)
                               : encode_pointwise_chunk(rec, n, h.record_length, h.format, extra);
    chunk_bytes.push_back(static_cast<std::uint32_t>(chunk.size()));
    append(out, chunk.data(), chunk.size());
    first += n;
  }
  store(out.data() + table_offset_at, static_cast<std::int64_t>(out.size()));
  append_le(out, static_cast<std::uint32_t>(0));
  append_le(out, static_cast<std::uint32_t>(chunk_bytes.size()));
  ArithmeticEncoder enc;
  IntegerCompressor ic(32, 2);
  std::int32_t prev = 0, prev_points = 0;
  for (std::size_t i = 0; i < chunk_bytes.size(); ++i) {
    if (variable_chunks) {
      ic.compress(enc, prev_points, static_cast<std::int32_t>(chunk_points[i]), 0);
      prev_points = static_cast<std::int32_t>(chunk_points[i]);
    }
    ic.compress(enc, prev, static_cast<std::int32_t>(chunk_bytes[i]), 1);
    prev = static_cast<std::int32_t>(chunk_bytes[i]);
  }
  enc.done();
  append(out, enc.out.data(), enc.out.size());
  return out;
}

}  // namespace treerecon::io
