#pragma once
// LAZ (LASzip-compressed LAS) point decoding, written from the LASzip format as laz-rs
// (github.com/laz-rs/laz-rs, MIT/Apache-2.0) implements it: arithmetic decoder, integer
// decompressor, the point10 v2 item coders (formats 0-3 + extra bytes) and the layered
// point14 v3 item coders (formats 6-8 + extra bytes), chunked with a chunk table.
// Internal to the io module.
#include <cstddef>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace treerecon::io {

// The LAS header fields the point data depends on, validated by parse_las_header.
struct LasHeader {
  int minor = 0;
  std::size_t header_size = 0;
  std::uint32_t vlr_count = 0;
  std::size_t point_offset = 0;
  int format = 0;           // point data record format, compression bits cleared
  bool compressed = false;  // bit 7 (or 6) of the format byte: LAZ
  std::size_t record_length = 0;
  std::uint64_t count = 0;
  double scale[3] = {1, 1, 1};
  double offset[3] = {0, 0, 0};
};

// Header of the LAS/LAZ file `data` (whole file). Throws InputError naming `source`.
LasHeader parse_las_header(const std::uint8_t* data, std::size_t size, const std::string& source);

// What the LASzip VLR (user id "laszip encoder", record 22204) says.
struct LazItem {
  int type = 0, size = 0, version = 0;
};
struct LazVlr {
  int compressor = 0;  // 1 pointwise, 2 pointwise chunked, 3 layered chunked
  int coder = 0;       // 0 arithmetic
  int version_major = 0, version_minor = 0, version_revision = 0;
  std::uint32_t chunk_size = 0;  // points per chunk; 0xFFFFFFFF: variable (in the chunk table)
  std::vector<LazItem> items;
};

// LASzip's name of an item type ("POINT10", "RGB14", "BYTE14", ...).
std::string laz_item_name(int type);

// The LASzip VLR of a compressed file. Throws InputError when it is missing or malformed.
LazVlr find_laz_vlr(const std::uint8_t* data, std::size_t size, const std::string& source, const LasHeader& header);

// Decodes every point record of the LAZ file `data` into count * record_length bytes: the
// bytes the uncompressed LAS file would hold. Chunks are decoded in parallel when there is a
// chunk table (the output does not depend on the thread count). Throws InputError naming
// `source` and the chunk / point at fault.
std::vector<std::uint8_t> decode_laz_points(const std::uint8_t* data, std::size_t size, const std::string& source,
                                            const LasHeader& header);

// Streaming form: decodes chunk by chunk (in parallel when there are several) into a buffer
// per chunk and hands each to `sink(first_point_index, records, count)`, possibly from
// several threads at once. An InputError thrown by `sink` is reported like a decoding error:
// the one of the lowest chunk wins, so the message does not depend on the thread count.
using LazChunkSink = std::function<void(std::uint64_t first, const std::uint8_t* records, std::size_t count)>;
void decode_laz_chunks(const std::uint8_t* data, std::size_t size, const std::string& source, const LasHeader& header,
                       const LazChunkSink& sink);

// The first point record of a LAZ file (stored raw at the start of the first chunk).
const std::uint8_t* laz_first_record(const std::uint8_t* data, std::size_t size, const std::string& source,
                                     const LasHeader& header);

// The point records of a LAS or LAZ file: LAS records are copied, LAZ records decoded.
std::vector<std::uint8_t> read_las_records(const std::uint8_t* data, std::size_t size, const std::string& source,
                                           LasHeader* header_out = nullptr);

}  // namespace treerecon::io
