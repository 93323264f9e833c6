// LAS 1.0-1.4 reader (ASPRS LAS specification 1.4 R15, public header block and point data
// record formats 0-10), and LAZ through laz_decoder.h (point formats 0-3, 6-8). Coordinates:
// X = Xint * scale + offset. Extra bytes per record (record length above the standard size)
// and VLR/EVLR contents (other than LASzip's) are ignored.
#include <cmath>
#include <cstring>
#include <mutex>

#include "io/laz_decoder.h"
#include "io/mapped_file.h"
#include "io/readers.h"
#include "treerecon/core/error.h"
#include "treerecon/core/file.h"
#include "treerecon/io/point_cloud_io.h"

namespace treerecon {
namespace io {

namespace {

template <class T>
T get(const std::uint8_t* data, std::size_t offset) {
  T v;
  std::memcpy(&v, data + offset, sizeof(T));  // LAS is little endian, as is the host
  return v;
}

// Standard record size and RGB offset (-1: none) per point data record format.
constexpr int kRecordSize[11] = {20, 28, 26, 34, 57, 63, 30, 36, 38, 59, 67};
constexpr int kRgbOffset[11] = {-1, -1, 20, 28, -1, 28, -1, 30, 30, -1, 30};

// LASzip compresses point records 4-10 times; a header promising more than this many times
// the compressed bytes is taken as corrupt rather than allocated for.
constexpr std::uint64_t kMaxLazExpansion = 1000;

std::string num(std::uint64_t v) { return std::to_string(v); }

}  // namespace

LasHeader parse_las_header(const std::uint8_t* data, std::size_t size, const std::string& source) {
  if (size == 0) throw InputError(source, "empty file");
  if (size < 4 || std::memcmp(data, "LASF", 4) != 0) {
    throw InputError(source, "not a LAS file (the signature is not 'LASF')");
  }
  if (size < 227) {
    throw InputError(source, "truncated LAS header: " + num(size) + " bytes, the public header block needs 227");
  }
  const int major = data[24];
  const int minor = data[25];
  if (major != 1 || minor > 4) {
    throw InputError(source, "LAS version " + std::to_string(major) + "." + std::to_string(minor) +
                                 " is not supported (1.0-1.4)");
  }
  const auto header_size = get<std::uint16_t>(data, 94);
  const auto point_offset = get<std::uint32_t>(data, 96);
  const int format_byte = data[104];
  const auto record_length = get<std::uint16_t>(data, 105);
  const std::size_t min_header = minor >= 4 ? 375 : minor == 3 ? 235 : 227;
  if (header_size < min_header) {
    throw InputError(source, "LAS 1." + std::to_string(minor) + " header size " + num(header_size) +
                                 " is too small (at least " + num(min_header) + ")");
  }
  if (header_size > size) {
    throw InputError(source, "header size " + num(header_size) + " is larger than the file (" + num(size) + " bytes)");
  }
  // LASzip marks compressed point data by setting bit 7 of the format byte (bit 6 in early files).
  const bool compressed = (format_byte & 0xC0) != 0;
  const int format = format_byte & 0x3F;
  if (format > 10) {
    throw InputError(source, "point data record format " + std::to_string(format) + " is not supported (LAS defines 0-10)");
  }
  if (record_length < kRecordSize[format]) {
    throw InputError(source, "point record length " + num(record_length) + " is shorter than format " +
                                 std::to_string(format) + " needs (" + std::to_string(kRecordSize[format]) + ")");
  }
  if (point_offset < header_size) {
    throw InputError(source, "offset to point data " + num(point_offset) + " lies inside the header (" +
                                 num(header_size) + " bytes)");
  }
  if (point_offset > size) {
    throw InputError(source, "offset to point data " + num(point_offset) + " is past the end of the file (" +
                                 num(size) + " bytes)");
  }
  std::uint64_t count = get<std::uint32_t>(data, 107);
  if (minor >= 4) {
    const auto count64 = get<std::uint64_t>(data, 247);
    if (count64 != 0 || format >= 6) count = count64;
    if (count == 0) count = get<std::uint32_t>(data, 107);
  }
  if (count == 0) throw InputError(source, "no points (the header's point count is 0)");
  if (!compressed) {
    const std::size_t available = (size - point_offset) / record_length;
    if (count > available) {
      throw InputError(source, "truncated: the header promises " + num(count) + " points of " + num(record_length) +
                                   " bytes but the file holds only " + num(available));
    }
  } else if (count / kMaxLazExpansion > (size - point_offset + 1) / record_length) {
    throw InputError(source, "the header promises " + num(count) + " points of " + num(record_length) + " bytes, more than " +
                                 std::to_string(kMaxLazExpansion) + " times the " + num(size - point_offset) +
                                 " bytes of compressed point data (corrupt count)");
  }
  LasHeader h;
  h.minor = minor;
  h.header_size = header_size;
  h.vlr_count = get<std::uint32_t>(data, 100);
  h.point_offset = point_offset;
  h.format = format;
  h.compressed = compressed;
  h.record_length = record_length;
  h.count = count;
  for (int k = 0; k < 3; ++k) {
    h.scale[k] = get<double>(data, 131 + 8 * static_cast<std::size_t>(k));
    h.offset[k] = get<double>(data, 155 + 8 * static_cast<std::size_t>(k));
    const char axis = static_cast<char>('X' + k);
    if (!std::isfinite(h.scale[k]) || h.scale[k] == 0) {
      throw InputError(source, std::string(1, axis) + " scale factor " + std::to_string(h.scale[k]) + " is not usable");
    }
    if (!std::isfinite(h.offset[k])) throw InputError(source, std::string(1, axis) + " offset is not finite");
  }
  return h;
}

std::vector<std::uint8_t> read_las_records(const std::uint8_t* data, std::size_t size, const std::string& source,
                                           LasHeader* header_out) {
  const LasHeader h = parse_las_header(data, size, source);
  if (header_out) *header_out = h;
  if (h.compressed) return decode_laz_points(data, size, source, h);
  const std::uint8_t* begin = data + h.point_offset;
  return std::vector<std::uint8_t>(begin, begin + static_cast<std::size_t>(h.count) * h.record_length);
}

PointCloud parse_las_point_cloud(const std::uint8_t* data, std::size_t size, const std::string& source,
                                 const ReadOptions& options, ReadStats* stats) {
  (void)options;  // LAS coordinates are integers: always finite
  const LasHeader h = parse_las_header(data, size, source);
  const int format = h.format;
  const std::size_t record_length = h.record_length;
  const double* scale = h.scale;
  const double* offset = h.offset;

  const auto n = static_cast<std::size_t>(h.count);
  PointCloud cloud;
  auto& pos = cloud.positions();
  auto& inten = cloud.intensity();
  const int rgb_at = kRgbOffset[format];
  std::vector<std::uint16_t> rgb16;
  pos.reserve(n);
  inten.reserve(n);
  if (rgb_at >= 0) rgb16.reserve(3 * n);
  advise_huge_pages(pos);
  advise_huge_pages(inten);
  advise_huge_pages(rgb16);
  pos.resize(n);
  inten.resize(n);
  if (rgb_at >= 0) rgb16.resize(3 * n);
  auto world = [&](const std::uint8_t* r) {
    return Eigen::Vector3d(get<std::int32_t>(r, 0) * scale[0] + offset[0], get<std::int32_t>(r, 4) * scale[1] + offset[1],
                           get<std::int32_t>(r, 8) * scale[2] + offset[2]);
  };
  const std::uint8_t* first = h.compressed ? laz_first_record(data, size, source, h) : data + h.point_offset;
  const Eigen::Vector3d origin = choose_origin(world(first));
  cloud.set_origin(origin);
  // Records [begin, begin + count) into the cloud's arrays; LAZ chunks call this in parallel
  // (disjoint slices), so the colour maximum is merged under a lock.
  std::uint16_t max_rgb = 0;
  std::mutex max_mutex;
  auto convert = [&](std::uint64_t begin, const std::uint8_t* rec, std::size_t count) {
    std::uint16_t local_max = 0;
    for (std::size_t j = 0; j < count; ++j, rec += record_length) {
      const std::size_t i = static_cast<std::size_t>(begin) + j;
      pos[i] = (world(rec) - origin).cast<float>();
      if (!pos[i].allFinite()) {
        throw InputError(source, "point " + num(i) + ": coordinates overflow (check the header's scale and offset)");
      }
      inten[i] = static_cast<float>(get<std::uint16_t>(rec, 12));
      if (rgb_at >= 0) {
        for (int k = 0; k < 3; ++k) {
          const auto c = get<std::uint16_t>(rec, static_cast<std::size_t>(rgb_at + 2 * k));
          rgb16[3 * i + static_cast<std::size_t>(k)] = c;
          local_max = std::max(local_max, c);
        }
      }
    }
    const std::lock_guard<std::mutex> lock(max_mutex);
    max_rgb = std::max(max_rgb, local_max);
  };
  // LAZ streams chunk by chunk: no buffer of all decoded records.
  if (h.compressed) decode_laz_chunks(data, size, source, h, convert);
  else convert(0, data + h.point_offset, n);
  if (rgb_at >= 0) {
    // The spec stores 16-bit colour; many writers put 8-bit values in it. Scale only if needed.
    const int shift = max_rgb > 255 ? 8 : 0;
    auto& col = cloud.colors();
    col.reserve(n);
    advise_huge_pages(col);
    col.resize(n);
    for (std::size_t i = 0; i < n; ++i) {
      for (int k = 0; k < 3; ++k) col[i][static_cast<std::size_t>(k)] = static_cast<std::uint8_t>(rgb16[3 * i + static_cast<std::size_t>(k)] >> shift);
    }
  }
  if (stats) stats->dropped_non_finite = 0;
  return cloud;
}

}  // namespace io

PointCloud read_las_point_cloud(const std::string& path) {
  const io::MappedFile bytes(path);
  return io::parse_las_point_cloud(bytes.data(), bytes.size(), path);
}

}  // namespace treerecon
