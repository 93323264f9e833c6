#pragma once
// LASzip's entropy coder, decoding side: the adaptive arithmetic decoder (A. Said, "Fast
// arithmetic coding", 2004, as LASzip uses it: 32-bit interval, 15-bit symbol and 13-bit bit
// models, periodic model updates, table look-up decoding), the integer decompressor
// (corrector classes k plus k-bit offset) and the streaming median of 5. Follows laz-rs
// (decoders.rs, models.rs, decompressors.rs, las/utils.rs; MIT/Apache-2.0). Internal.
#include <algorithm>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

namespace treerecon::io::laz {

// Thrown by the decoder when the compressed bytes end early or make no sense; the chunk
// driver turns it into an InputError naming the file, chunk and point.
struct DataError {
  std::string what;
};

constexpr std::uint32_t kMaxLength = 0xFFFFFFFFu;  // initial interval length
constexpr std::uint32_t kMinLength = 0x01000000u;  // renormalise below this
constexpr std::uint32_t kDmLengthShift = 15;       // symbol models: length bits discarded
constexpr std::uint32_t kDmMaxCount = 1u << kDmLengthShift;
constexpr std::uint32_t kBmLengthShift = 13;  // bit models
constexpr std::uint32_t kBmMaxCount = 1u << kBmLengthShift;

class SymbolModel {
 public:
  explicit SymbolModel(std::uint32_t symbols) : symbols_(symbols), last_symbol_(symbols - 1) {
    if (symbols > 16) {
      std::uint32_t table_bits = 3;
      while (symbols > (1u << (table_bits + 2))) ++table_bits;
      table_size_ = 1u << table_bits;
      table_shift_ = kDmLengthShift - table_bits;
      decoder_table_.assign(table_size_ + 2, 0);
    }
    distribution_.assign(symbols, 0);
    symbol_count_.assign(symbols, 1);
    update_cycle_ = symbols;
    update();
    update_cycle_ = symbols_until_update_ = (symbols + 6) >> 1;
  }

  void update() {
    total_count_ += update_cycle_;
    if (total_count_ > kDmMaxCount) {  // halve the counts
      total_count_ = 0;
      for (auto& c : symbol_count_) {
        c = (c + 1) >> 1;
        total_count_ += c;
      }
    }
    const std::uint32_t scale = 0x80000000u / total_count_;
    std::uint32_t sum = 0;
    if (table_size_ == 0) {
      for (std::uint32_t k = 0; k < symbols_; ++k) {
        distribution_[k] = (scale * sum) >> (31 - kDmLengthShift);
        sum += symbol_count_[k];
      }
    } else {
      std::uint32_t s = 0;
      for (std::uint32_t k = 0; k < symbols_; ++k) {
        distribution_[k] = (scale * sum) >> (31 - kDmLengthShift);
        sum += symbol_count_[k];
        const std::uint32_t w = distribution_[k] >> table_shift_;
        while (s < w) decoder_table_[++s] = k - 1;
      }
      decoder_table_[0] = 0;
      while (s <= table_size_) decoder_table_[++s] = symbols_ - 1;
    }
    update_cycle_ = (5 * update_cycle_) >> 2;
    const std::uint32_t max_cycle = (symbols_ + 6) << 3;
    if (update_cycle_ > max_cycle) update_cycle_ = max_cycle;
    symbols_until_update_ = update_cycle_;
  }

  std::uint32_t symbols_, last_symbol_;
  std::uint32_t table_size_ = 0, table_shift_ = 0;
  std::uint32_t total_count_ = 0, update_cycle_ = 0, symbols_until_update_ = 0;
  std::vector<std::uint32_t> distribution_, symbol_count_, decoder_table_;
};

struct BitModel {
  std::uint32_t bit_0_count = 1, bit_count = 2, bit_0_prob = 1u << (kBmLengthShift - 1);
  std::uint32_t bits_until_update = 4, update_cycle = 4;

  void update() {
    bit_count += update_cycle;
    if (bit_count > kBmMaxCount) {
      bit_count = (bit_count + 1) >> 1;
      bit_0_count = (bit_0_count + 1) >> 1;
      if (bit_0_count == bit_count) ++bit_count;
    }
    const std::uint32_t scale = 0x80000000u / bit_count;
    bit_0_prob = (bit_0_count * scale) >> (31 - kBmLengthShift);
    update_cycle = (5 * update_cycle) >> 2;
    if (update_cycle > 64) update_cycle = 64;
    bits_until_update = update_cycle;
  }
};

class ArithmeticDecoder {
 public:
  // Starts decoding the bytes [begin, end): reads the 4 initial bytes.
  void init(const std::uint8_t* begin, const std::uint8_t* end) {
    p_ = begin;
    end_ = end;
    length_ = kMaxLength;
    value_ = 0;
    for (int i = 0; i < 4; ++i) value_ = (value_ << 8) | next_byte();
  }

  std::uint32_t decode_bit(BitModel& m) {
    const std::uint32_t x = m.bit_0_prob * (length_ >> kBmLengthShift);
    const std::uint32_t sym = value_ >= x ? 1u : 0u;
    if (sym == 0) {
      length_ = x;
      ++m.bit_0_count;
    } else {
      value_ -= x;
      length_ -= x;
    }
    if (length_ < kMinLength) renorm();
    if (--m.bits_until_update == 0) m.update();
    return sym;
  }

  std::uint32_t decode_symbol(SymbolModel& m) {
    std::uint32_t sym, n, x, y = length_;
    if (!m.decoder_table_.empty()) {
      length_ >>= kDmLengthShift;
      const std::uint32_t dv = value_ / length_;
      // Valid data keep t <= table_size; the clamp only keeps corrupt data in bounds.
      const std::uint32_t t = std::min(dv >> m.table_shift_, m.table_size_);
      sym = m.decoder_table_[t];
      n = m.decoder_table_[t + 1] + 1;
      while (n > sym + 1) {  // bisection
        const std::uint32_t k = (sym + n) >> 1;
        if (m.distribution_[k] > dv) n = k;
        else sym = k;
      }
      x = m.distribution_[sym] * length_;
      if (sym != m.last_symbol_) y = m.distribution_[sym + 1] * length_;
    } else {
      x = sym = 0;
      length_ >>= kDmLengthShift;
      n = m.symbols_;
      std::uint32_t k = n >> 1;
      do {
        const std::uint32_t z = length_ * m.distribution_[k];
        if (z > value_) {
          n = k;
          y = z;
        } else {
          sym = k;
          x = z;
        }
        k = (sym + n) >> 1;
      } while (k != sym);
    }
    value_ -= x;
    length_ = y - x;
    if (length_ < kMinLength) renorm();
    ++m.symbol_count_[sym];
    if (--m.symbols_until_update_ == 0) m.update();
    return sym;
  }

  std::uint32_t read_bits(std::uint32_t bits) {
    if (bits > 19) {
      const std::uint32_t low = read_short();
      const std::uint32_t high = read_bits(bits - 16);
      return (high << 16) | low;
    }
    length_ >>= bits;
    const std::uint32_t sym = value_ / length_;
    value_ -= length_ * sym;
    if (length_ < kMinLength) renorm();
    return sym;
  }

  std::uint32_t read_short() {
    length_ >>= 16;
    const std::uint32_t sym = value_ / length_;
    value_ -= length_ * sym;
    if (length_ < kMinLength) renorm();
    return sym;
  }

  std::uint32_t read_int() {
    const std::uint32_t low = read_short();
    const std::uint32_t high = read_short();
    return (high << 16) | low;
  }

 private:
  std::uint8_t next_byte() {
    if (p_ == end_) throw DataError{"the compressed data end early"};
    return *p_++;
  }
  void renorm() {
    do {
      value_ = (value_ << 8) | next_byte();
      length_ <<= 8;
    } while (length_ < kMinLength);
  }

  const std::uint8_t* p_ = nullptr;
  const std::uint8_t* end_ = nullptr;
  std::uint32_t value_ = 0, length_ = kMaxLength;
};

// A symbol model created on first use (LASzip creates most context models lazily; a fresh
// model is the same whenever it is made, so this only saves time).
class LazyModel {
 public:
  SymbolModel& get(std::uint32_t symbols) {
    if (!m_) m_ = std::make_unique<SymbolModel>(symbols);
    return *m_;
  }

 private:
  std::unique_ptr<SymbolModel> m_;
};

// Integer decompressor: the corrector (real - prediction) is coded as its bit-length class k
// (one symbol model per context) and then k bits (small k with a model, high bits of large k
// raw). `bits` is the value range in bits (32: wrap around the full int32 range).
class IntegerDecompressor {
 public:
  IntegerDecompressor(std::uint32_t bits, std::uint32_t contexts, std::uint32_t bits_high = 8) : bits_high_(bits_high) {
    if (bits != 0 && bits < 32) {
      corr_bits_ = bits;
      corr_range_ = 1u << bits;
      corr_min_ = -static_cast<std::int32_t>(corr_range_ / 2);
    } else {
      corr_bits_ = 32;
      corr_range_ = 0;
      corr_min_ = INT32_MIN;
    }
    bits_models_ = std::vector<LazyModel>(contexts);
    corrector_ = std::vector<LazyModel>(corr_bits_);  // made on first use: most k never occur
  }

  std::int32_t decompress(ArithmeticDecoder& dec, std::int32_t pred, std::uint32_t context) {
    k_ = dec.decode_symbol(bits_models_[context].get(corr_bits_ + 1));
    std::int32_t c;
    if (k_ != 0) {
      if (k_ < 32) {
        std::uint32_t cu;
        SymbolModel& m = corrector_[k_ - 1].get(k_ <= bits_high_ ? 1u << k_ : 1u << bits_high_);
        if (k_ <= bits_high_) {
          cu = dec.decode_symbol(m);
        } else {
          const std::uint32_t k1 = k_ - bits_high_;
          cu = dec.decode_symbol(m);
          cu = (cu << k1) | dec.read_bits(k1);
        }
        // c in [0, 2^(k-1)) means negative correctors, [2^(k-1), 2^k) positive ones.
        if (cu >= (1u << (k_ - 1))) c = static_cast<std::int32_t>(cu + 1);
        else c = static_cast<std::int32_t>(cu - ((1u << k_) - 1));
      } else {
        c = corr_min_;
      }
    } else {
      c = static_cast<std::int32_t>(dec.decode_bit(corrector0_));
    }
    std::int32_t real = static_cast<std::int32_t>(static_cast<std::uint32_t>(pred) + static_cast<std::uint32_t>(c));
    if (corr_range_ != 0) {
      if (real < 0) real += static_cast<std::int32_t>(corr_range_);
      else if (real >= static_cast<std::int32_t>(corr_range_)) real -= static_cast<std::int32_t>(corr_range_);
    }
    return real;
  }

  std::uint32_t k() const { return k_; }

 private:
  std::uint32_t bits_high_;
  std::uint32_t corr_bits_ = 0, corr_range_ = 0;
  std::int32_t corr_min_ = 0;
  std::uint32_t k_ = 0;
  std::vector<LazyModel> bits_models_;
  BitModel corrector0_;
  std::vector<LazyModel> corrector_;
};

// Median of the last 5 values, kept sorted incrementally (LASzip's StreamingMedian5).
struct Median5 {
  std::int32_t v[5] = {0, 0, 0, 0, 0};
  bool high = true;

  std::int32_t get() const { return v[2]; }
  void add(std::int32_t x) {
    if (high) {
      if (x < v[2]) {
        v[4] = v[3];
        v[3] = v[2];
        if (x < v[0]) {
          v[2] = v[1];
          v[1] = v[0];
          v[0] = x;
        } else if (x < v[1]) {
          v[2] = v[1];
          v[1] = x;
        } else {
          v[2] = x;
        }
      } else {
        if (x < v[3]) {
          v[4] = v[3];
          v[3] = x;
        } else {
          v[4] = x;
        }
        high = false;
      }
    } else {
      if (v[2] < x) {
        v[0] = v[1];
        v[1] = v[2];
        if (v[4] < x) {
          v[2] = v[3];
          v[3] = v[4];
          v[4] = x;
        } else if (v[3] < x) {
          v[2] = v[3];
          v[3] = x;
        } else {
          v[2] = x;
        }
      } else {
        if (v[1] < x) {
          v[0] = v[1];
          v[1] = x;
        } else {
          v[0] = x;
        }
        high = true;
      }
    }
  }
};

}  // namespace treerecon::io::laz
