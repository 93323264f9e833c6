#pragma once
// File helpers: atomic writes (temporary file + rename, so a failure never leaves a
// half-written output), whole-file reads, extensions.
#include <cstdint>
#include <functional>
#include <ostream>
#include <string>
#include <vector>

namespace treerecon {

// Calls `write` with a binary stream on a temporary file beside `path`, then renames it to
// `path`. If `write` throws or the stream fails, the temporary file is removed, `path` is left
// as it was, and the error propagates (stream failures as IoError).
void write_file_atomically(const std::string& path, const std::function<void(std::ostream&)>& write);

// Reads a whole file; throws IoError if it cannot be opened or read.
std::vector<std::uint8_t> read_file_bytes(const std::string& path);

// Lower-case extension without the dot ("PLY" -> "ply"); "" if none.
std::string file_extension(const std::string& path);

// Throws IoError unless `path` names a readable regular file.
void require_readable_file(const std::string& path);

}  // namespace treerecon
