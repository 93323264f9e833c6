// LAZ point decoding: the LASzip VLR, the chunk table and the chunk loop (see laz_decoder.h).
// Layout (LASzip, as laz-rs las/laszip/*.rs documents it): the point data start with the
// int64 offset of the chunk table, then the chunks; every chunk starts with one raw point
// record. Pointwise chunks (compressor 2) continue with one arithmetic-coded stream; layered
// chunks (compressor 3) with a uint32 point count, the uint32 byte size of every layer and
// the layers. The chunk table: uint32 version (0), uint32 chunk count, then arithmetic-coded
// (integer decompressor, 32 bits, 2 contexts) per chunk its point count (variable-size chunks
// only, context 0) and its byte count (context 1), each predicted by the previous chunk's.
#include "io/laz_decoder.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cstring>
#include <memory>
#include <optional>

#include "io/laz_items.h"
#include "treerecon/core/error.h"

namespace treerecon::io {

namespace {

using laz::load;

constexpr std::uint16_t kLazRecordId = 22204;
constexpr const char* kLazUserId = "laszip encoded";
constexpr std::size_t kVlrHeaderSize = 54;
constexpr std::uint32_t kVariableChunks = 0xFFFFFFFFu;

// LASzip item types.
enum ItemType : int { kByte = 0, kPoint10 = 6, kGpsTime11 = 7, kRgb12 = 8, kPoint14 = 10, kRgb14 = 11, kRgbNir14 = 12, kByte14 = 14 };

std::string num(std::uint64_t v) { return std::to_string(v); }

struct Chunk {
  std::uint64_t first_point = 0, points = 0;
  std::size_t begin = 0, end = 0;  // byte range in the file
};

// Pointwise (point10 v2 family) chunk decoder.
class PointwiseChunk {
 public:
  explicit PointwiseChunk(const LazVlr& vlr) {
    for (const LazItem& it : vlr.items) {
      kinds_.push_back(it.type);
      sizes_.push_back(static_cast<std::size_t>(it.size));
      if (it.type == kPoint10) point_ = std::make_unique<laz::Point10V2>();
      else if (it.type == kGpsTime11) gps_ = std::make_unique<laz::GpsTimeV2>();
      else if (it.type == kRgb12) rgb_ = std::make_unique<laz::RgbV2>();
      else bytes_.push_back(std::make_unique<laz::BytesV2>(it.size));
    }
  }

  void decode(const std::uint8_t* begin, const std::uint8_t* end, std::uint64_t points, std::size_t record_length,
              std::uint8_t* out, std::uint64_t& done) {
    if (static_cast<std::size_t>(end - begin) < record_length) throw laz::DataError{"the chunk is shorter than one point record"};
    std::memcpy(out, begin, record_length);
    for_items(out, [&](int kind, std::size_t b, std::uint8_t* p) {
      if (kind == kPoint10) point_->first(p);
      else if (kind == kGpsTime11) gps_->first(p);
      else if (kind == kRgb12) rgb_->first(p);
      else bytes_[b]->first(p);
    });
    done = 1;
    if (points <= 1) return;
    laz::ArithmeticDecoder dec;
    dec.init(begin + record_length, end);
    for (std::uint64_t i = 1; i < points; ++i) {
      std::uint8_t* rec = out + i * record_length;
      for_items(rec, [&](int kind, std::size_t b, std::uint8_t* p) {
        if (kind == kPoint10) point_->decode(dec, p);
        else if (kind == kGpsTime11) gps_->decode(dec, p);
        else if (kind == kRgb12) rgb_->decode(dec, p);
        else bytes_[b]->decode(dec, p);
      });
      done = i + 1;
    }
  }

 private:
  template <class F>
  void for_items(std::uint8_t* rec, F&& f) {
    std::size_t b = 0;
    for (std::size_t k = 0; k < kinds_.size(); ++k) {
      const bool is_bytes = kinds_[k] == kByte;
      f(kinds_[k], b, rec);
      if (is_bytes) ++b;
      rec += sizes_[k];
    }
  }

  std::vector<int> kinds_;
  std::vector<std::size_t> sizes_;
  std::unique_ptr<laz::Point10V2> point_;
  std::unique_ptr<laz::GpsTimeV2> gps_;
  std::unique_ptr<laz::RgbV2> rgb_;
  std::vector<std::unique_ptr<laz::BytesV2>> bytes_;
};

// Layered (point14 v3 family) chunk decoder.
class LayeredChunk {
 public:
  explicit LayeredChunk(const LazVlr& vlr) {
    for (const LazItem& it : vlr.items) {
      if (it.type == kPoint14) point_ = std::make_unique<laz::Point14V3>();
      else if (it.type == kRgb14) rgb_ = std::make_unique<laz::RgbV3>();
      else if (it.type == kRgbNir14) {
        rgb_ = std::make_unique<laz::RgbV3>();
        nir_ = std::make_unique<laz::NirV3>();
      } else {
        bytes_ = std::make_unique<laz::BytesV3>(it.size);
        bytes_size_ = static_cast<std::size_t>(it.size);
      }
    }
  }

  void decode(const std::uint8_t* begin, const std::uint8_t* end, std::uint64_t points, std::size_t record_length,
              std::uint8_t* out, std::uint64_t& done) {
    const std::uint8_t* p = begin;
    auto need = [&](std::size_t n) {
      if (static_cast<std::size_t>(end - p) < n) throw laz::DataError{"the chunk ends inside its header or layers"};
    };
    need(record_length);
    std::memcpy(out, p, record_length);
    p += record_length;
    const int context = point_->first(out);
    std::size_t at = laz::Point14V3::kSize;
    if (rgb_) {
      rgb_->first(out + at, context);
      at += laz::RgbV3::kSize;
    }
    if (nir_) {
      nir_->first(out + at, context);
      at += laz::NirV3::kSize;
    }
    if (bytes_) bytes_->first(out + at, context);
    done = 1;
    if (points <= 1) return;

    need(4);
    p += 4;  // the chunk's point count; the chunk table (or the header) is authoritative
    std::vector<laz::Layer*> layers;
    for (auto& l : point_->layers) layers.push_back(&l);
    if (rgb_) layers.push_back(&rgb_->layer);
    if (nir_) layers.push_back(&nir_->layer);
    if (bytes_) {
      for (auto& l : bytes_->layers) layers.push_back(&l);
    }
    need(4 * layers.size());
    for (laz::Layer* l : layers) {
      l->size = load<std::uint32_t>(p);
      p += 4;
    }
    for (laz::Layer* l : layers) {
      need(l->size);
      l->begin = p;
      p += l->size;
    }
    if (point_->layers[0].size == 0) throw laz::DataError{"the coordinate layer is empty"};
    for (laz::Layer* l : layers) l->start();

    for (std::uint64_t i = 1; i < points; ++i) {
      std::uint8_t* rec = out + i * record_length;
      const int ctx = point_->decode(rec);
      std::size_t a = laz::Point14V3::kSize;
      if (rgb_) {
        rgb_->decode(rec + a, ctx);
        a += laz::RgbV3::kSize;
      }
      if (nir_) {
        nir_->decode(rec + a, ctx);
        a += laz::NirV3::kSize;
      }
      if (bytes_) bytes_->decode(rec + a, ctx);
      done = i + 1;
    }
  }

 private:
  std::unique_ptr<laz::Point14V3> point_;
  std::unique_ptr<laz::RgbV3> rgb_;
  std::unique_ptr<laz::NirV3> nir_;
  std::unique_ptr<laz::BytesV3> bytes_;
  std::size_t bytes_size_ = 0;
};

// Which items each point format needs, in record order (LASzip's item lists).
void check_items(const LazVlr& vlr, const LasHeader& h, const std::string& source) {
  const bool layered = vlr.compressor == 3;
  std::size_t total = 0;
  for (const LazItem& it : vlr.items) total += static_cast<std::size_t>(it.size);
  if (total != h.record_length) {
    throw InputError(source, "the LAZ items describe " + num(total) + "-byte records but the header says " +
                                 num(h.record_length));
  }
  static constexpr int kBase[11] = {kPoint10, kPoint10, kPoint10, kPoint10, -1, -1, kPoint14, kPoint14, kPoint14, -1, -1};
  if (h.format > 10 || kBase[h.format] < 0) {
    throw InputError(source, "LAZ point format " + std::to_string(h.format) +
                                 " is not supported (supported: 0-3 and 6-8; waveform formats are not)");
  }
  std::vector<int> expect;
  if (kBase[h.format] == kPoint10) {
    expect.push_back(kPoint10);
    if (h.format == 1 || h.format == 3) expect.push_back(kGpsTime11);
    if (h.format == 2 || h.format == 3) expect.push_back(kRgb12);
  } else {
    expect.push_back(kPoint14);
    if (h.format == 7) expect.push_back(kRgb14);
    if (h.format == 8) expect.push_back(kRgbNir14);
  }
  const int bytes_type = kBase[h.format] == kPoint10 ? kByte : kByte14;
  const int want_version = kBase[h.format] == kPoint10 ? 2 : 3;
  if ((kBase[h.format] == kPoint10) == layered) {
    throw InputError(source, "LAZ compressor " + std::to_string(vlr.compressor) + " does not fit point format " +
                                 std::to_string(h.format) + (layered ? " (layered coding is for formats 6-10)" : " (formats 6-10 need layered coding)"));
  }
  std::size_t k = 0;
  for (; k < vlr.items.size() && k < expect.size(); ++k) {
    if (vlr.items[k].type != expect[k]) break;
  }
  const bool prefix_ok = k == expect.size();
  bool rest_ok = prefix_ok;
  for (std::size_t j = expect.size(); rest_ok && j < vlr.items.size(); ++j) rest_ok = vlr.items[j].type == bytes_type;
  if (!prefix_ok || !rest_ok || vlr.items.size() > expect.size() + 1) {
    std::string got;
    for (const LazItem& it : vlr.items) got += (got.empty() ? "" : " ") + laz_item_name(it.type);
    throw InputError(source, "LAZ items [" + got + "] do not match point format " + std::to_string(h.format));
  }
  static constexpr int kItemSize[15] = {0, 0, 0, 0, 0, 0, 20, 8, 6, 0, 30, 6, 8, 0, 0};
  for (const LazItem& it : vlr.items) {
    if (it.version != want_version) {
      throw InputError(source, "LAZ item " + laz_item_name(it.type) + " version " + std::to_string(it.version) +
                                   " is not supported (supported: point10 items v2, point14 items v3)");
    }
    if (it.type != kByte && it.type != kByte14 && it.size != kItemSize[it.type]) {
      throw InputError(source, "LAZ item " + laz_item_name(it.type) + " has size " + std::to_string(it.size) + " (expected " +
                                   std::to_string(kItemSize[it.type]) + ")");
    }
    if ((it.type == kByte || it.type == kByte14) && it.size == 0) throw InputError(source, "LAZ extra-bytes item of size 0");
  }
}

// The chunk table: byte ranges and point counts of every chunk.
std::vector<Chunk> read_chunks(const std::uint8_t* data, std::size_t size, const std::string& source, const LasHeader& h,
                               const LazVlr& vlr) {
  const std::size_t start = h.point_offset;
  if (size - start < 8) throw InputError(source, "truncated LAZ: no chunk table offset after the header");
  const std::size_t first = start + 8;
  std::int64_t table = load<std::int64_t>(data + start);
  if (table <= static_cast<std::int64_t>(start)) {  // a streaming writer leaves it at the end of the file
    if (size >= first + 8) table = load<std::int64_t>(data + size - 8);
  }
  const std::uint64_t chunk_points = vlr.chunk_size;
  const bool variable = chunk_points == kVariableChunks;
  if (!variable && chunk_points == 0) throw InputError(source, "LAZ chunk size is 0");
  std::vector<Chunk> chunks;
  if (table <= static_cast<std::int64_t>(start) || static_cast<std::uint64_t>(table) > size) {
    // No usable chunk table: fine for a single fixed-size chunk, which runs to the file end.
    if (!variable && h.count <= chunk_points) {
      chunks.push_back({0, h.count, first, size});
      return chunks;
    }
    throw InputError(source, "LAZ chunk table offset " + std::to_string(table) + " is not inside the file (" + num(size) +
                                 " bytes): the file is truncated or the chunk table is missing");
  }
  const auto table_at = static_cast<std::size_t>(table);
  if (size - table_at < 8) throw InputError(source, "LAZ chunk table at byte " + num(table_at) + " is truncated");
  const auto version = load<std::uint32_t>(data + table_at);
  const auto n = load<std::uint32_t>(data + table_at + 4);
  if (version != 0) throw InputError(source, "LAZ chunk table version " + num(version) + " is not supported (0)");
  if (n == 0 || n > h.count) {
    throw InputError(source, "corrupt LAZ chunk table: " + num(n) + " chunks for " + num(h.count) + " points");
  }
  if (!variable) {
    const std::uint64_t expect = (h.count + chunk_points - 1) / chunk_points;
    if (n != expect) {
      throw InputError(source, "corrupt LAZ chunk table: " + num(n) + " chunks, but " + num(h.count) + " points in chunks of " +
                                   num(chunk_points) + " make " + num(expect));
    }
  }
  laz::ArithmeticDecoder dec;
  laz::IntegerDecompressor ic(32, 2);
  std::int32_t prev_points = 0, prev_bytes = 0;
  std::uint64_t point = 0;
  std::size_t at = first;
  try {
    dec.init(data + table_at + 8, data + size);
    for (std::uint32_t i = 0; i < n; ++i) {
      Chunk c;
      if (variable) {
        prev_points = ic.decompress(dec, prev_points, 0);
        c.points = static_cast<std::uint32_t>(prev_points);
      } else {
        c.points = std::min<std::uint64_t>(chunk_points, h.count - point);
      }
      prev_bytes = ic.decompress(dec, prev_bytes, 1);
      const auto bytes = static_cast<std::uint32_t>(prev_bytes);
      c.first_point = point;
      c.begin = at;
      if (bytes > table_at - at) {
        throw InputError(source, "corrupt LAZ chunk table: chunk " + num(i) + " of " + num(bytes) +
                                     " bytes runs past the chunk table at byte " + num(table_at));
      }
      if (c.points == 0 || c.points > h.count - point) {
        throw InputError(source, "corrupt LAZ chunk table: chunk " + num(i) + " holds " + num(c.points) + " points, " +
                                     num(h.count - point) + " remain");
      }
      c.end = at + bytes;
      at = c.end;
      point += c.points;
      chunks.push_back(c);
    }
  } catch (const laz::DataError&) {
    throw InputError(source, "corrupt LAZ chunk table at byte " + num(table_at) + ": its compressed entries end early");
  }
  if (point != h.count) {
    throw InputError(source, "corrupt LAZ chunk table: its chunks hold " + num(point) + " points, the header says " + num(h.count));
  }
  return chunks;
}

}  // namespace

std::string laz_item_name(int type) {
  switch (type) {
    case kByte: return "BYTE";
    case kPoint10: return "POINT10";
    case kGpsTime11: return "GPSTIME11";
    case kRgb12: return "RGB12";
    case 9: return "WAVEPACKET13";
    case kPoint14: return "POINT14";
    case kRgb14: return "RGB14";
    case kRgbNir14: return "RGBNIR14";
    case 13: return "WAVEPACKET14";
    case kByte14: return "BYTE14";
    default: return "type " + std::to_string(type);
  }
}

LazVlr find_laz_vlr(const std::uint8_t* data, std::size_t size, const std::string& source, const LasHeader& h) {
  (void)size;  // parse_las_header checked point_offset <= size; VLRs lie before it
  std::size_t at = h.header_size;
  for (std::uint32_t i = 0; i < h.vlr_count; ++i) {
    if (at > h.point_offset || h.point_offset - at < kVlrHeaderSize) {
      throw InputError(source, "VLR " + num(i) + " at byte " + num(at) + " runs past the start of the point data (byte " +
                                   num(h.point_offset) + ")");
    }
    const std::uint8_t* v = data + at;
    const auto record_id = load<std::uint16_t>(v + 18);
    const auto length = load<std::uint16_t>(v + 20);
    if (h.point_offset - at - kVlrHeaderSize < length) {
      throw InputError(source, "VLR " + num(i) + " (" + num(length) + " bytes) runs past the start of the point data");
    }
    char user[17] = {};
    std::memcpy(user, v + 2, 16);
    if (record_id == kLazRecordId && std::strcmp(user, kLazUserId) == 0) {
      const std::uint8_t* p = v + kVlrHeaderSize;
      if (length < 34) throw InputError(source, "LASzip VLR is " + num(length) + " bytes, needs at least 34");
      LazVlr vlr;
      vlr.compressor = load<std::uint16_t>(p);
      vlr.coder = load<std::uint16_t>(p + 2);
      vlr.version_major = p[4];
      vlr.version_minor = p[5];
      vlr.version_revision = load<std::uint16_t>(p + 6);
      vlr.chunk_size = load<std::uint32_t>(p + 12);
      const auto items = load<std::uint16_t>(p + 32);
      if (length < 34 + 6 * static_cast<std::size_t>(items)) {
        throw InputError(source, "LASzip VLR lists " + num(items) + " items but holds only " + num(length) + " bytes");
      }
      for (std::uint16_t k = 0; k < items; ++k) {
        const std::uint8_t* q = p + 34 + 6 * k;
        vlr.items.push_back({load<std::uint16_t>(q), load<std::uint16_t>(q + 2), load<std::uint16_t>(q + 4)});
      }
      if (vlr.items.empty()) throw InputError(source, "LASzip VLR lists no items");
      return vlr;
    }
    at += kVlrHeaderSize + length;
  }
  throw InputError(source, "the point format's compression bit is set (LAZ) but there is no LASzip VLR "
                           "(user id 'laszip encoded', record 22204) among the " + num(h.vlr_count) + " VLRs");
}

namespace {

struct LazPlan {
  LazVlr vlr;
  std::vector<Chunk> chunks;
};

LazPlan plan_laz(const std::uint8_t* data, std::size_t size, const std::string& source, const LasHeader& h) {
  LazPlan plan;
  plan.vlr = find_laz_vlr(data, size, source, h);
  const LazVlr& vlr = plan.vlr;
  if (vlr.coder != 0) throw InputError(source, "LAZ coder " + std::to_string(vlr.coder) + " is not supported (0: arithmetic)");
  if (vlr.compressor < 1 || vlr.compressor > 3) {
    throw InputError(source, "LAZ compressor " + std::to_string(vlr.compressor) +
                                 " is not supported (1 pointwise, 2 pointwise chunked, 3 layered chunked)");
  }
  check_items(vlr, h, source);
  if (vlr.compressor == 1) {  // one stream, no chunk table
    plan.chunks.push_back({0, h.count, h.point_offset, size});
  } else {
    plan.chunks = read_chunks(data, size, source, h, vlr);
  }
  return plan;
}

}  // namespace

const std::uint8_t* laz_first_record(const std::uint8_t* data, std::size_t size, const std::string& source,
                                     const LasHeader& h) {
  const LazPlan plan = plan_laz(data, size, source, h);
  const Chunk& c = plan.chunks.front();
  if (c.end - c.begin < h.record_length) {
    throw InputError(source, "corrupt or truncated LAZ data in chunk 0: shorter than one point record");
  }
  return data + c.begin;
}

void decode_laz_chunks(const std::uint8_t* data, std::size_t size, const std::string& source, const LasHeader& h,
                       const LazChunkSink& sink) {
  const LazPlan plan = plan_laz(data, size, source, h);
  const auto& chunks = plan.chunks;
  std::vector<std::optional<std::string>> errors(chunks.size());
  tbb::parallel_for(std::size_t{0}, chunks.size(), [&](std::size_t i) {
    const Chunk& c = chunks[i];
    std::uint64_t done = 0;
    try {
      std::vector<std::uint8_t> buffer(static_cast<std::size_t>(c.points) * h.record_length);
      if (plan.vlr.compressor == 3) {
        LayeredChunk(plan.vlr).decode(data + c.begin, data + c.end, c.points, h.record_length, buffer.data(), done);
      } else {
        PointwiseChunk(plan.vlr).decode(data + c.begin, data + c.end, c.points, h.record_length, buffer.data(), done);
      }
      sink(c.first_point, buffer.data(), static_cast<std::size_t>(c.points));
    } catch (const laz::DataError& e) {
      errors[i] = "corrupt or truncated LAZ data in chunk " + num(i) + " (bytes " + num(c.begin) + "-" + num(c.end) +
                  "), at point " + num(c.first_point + done) + ": " + e.what;
    } catch (const InputError& e) {
      errors[i] = e.detail();
    }
  });
  for (const auto& e : errors) {
    if (e) throw InputError(source, *e);  // the first chunk at fault, whatever the thread order
  }
}

std::vector<std::uint8_t> decode_laz_points(const std::uint8_t* data, std::size_t size, const std::string& source,
                                            const LasHeader& h) {
  std::vector<std::uint8_t> out(static_cast<std::size_t>(h.count) * h.record_length);
  decode_laz_chunks(data, size, source, h, [&](std::uint64_t first, const std::uint8_t* records, std::size_t n) {
    std::memcpy(out.data() + first * h.record_length, records, n * h.record_length);
  });
  return out;
}

}  // namespace treerecon::io
