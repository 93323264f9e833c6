#pragma once
// LAZ encoding (LASzip layout, fixed-size chunks with a chunk table): the mirror of
// laz_decoder.h, following laz-rs' compressors (MIT/Apache-2.0). Point formats 0-3 (point10
// v2 items) and 6-8 (layered point14 v3 items), with extra bytes. Used by the tests to
// round-trip varied formats through our decoder and the reference decoder laz-perf.
// Internal to the io module.
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace treerecon::io {

// Compresses the uncompressed LAS file `las` (whole file, no EVLRs) into a LAZ file: same
// header and VLRs plus the LASzip VLR, points in chunks of `chunk_size`. With
// `variable_chunks` the chunks alternate between chunk_size / 3 + 1 and chunk_size points and
// the chunk table stores every chunk's point count (LASzip's variable-size chunks). Throws
// InputError (naming `source`) for formats it cannot encode.
std::vector<std::uint8_t> encode_laz(const std::uint8_t* las, std::size_t size, const std::string& source,
                                     std::uint32_t chunk_size = 50000, bool variable_chunks = false);

}  // namespace treerecon::io
