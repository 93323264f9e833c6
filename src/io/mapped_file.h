#pragma once
// A whole input file in memory: memory-mapped read-only (no copy, no zero-fill), or read into
// a buffer where mapping is not possible. Throws IoError like read_file_bytes. Internal to io.
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace treerecon::io {

class MappedFile {
 public:
  explicit MappedFile(const std::string& path);
  ~MappedFile();
  MappedFile(const MappedFile&) = delete;
  MappedFile& operator=(const MappedFile&) = delete;

  const std::uint8_t* data() const noexcept { return data_; }
  std::size_t size() const noexcept { return size_; }

 private:
  const std::uint8_t* data_ = nullptr;
  std::size_t size_ = 0;
  void* map_ = nullptr;
  std::vector<std::uint8_t> buffer_;
};

// Asks the kernel to back a large, freshly reserved buffer with transparent huge pages (Linux
// THP in "madvise" mode), which cuts the page faults of filling it by ~500x. A hint only.
void advise_huge_pages(const void* data, std::size_t bytes) noexcept;

template <class Vec>
void advise_huge_pages(const Vec& v) noexcept {
  advise_huge_pages(v.data(), v.capacity() * sizeof(typename Vec::value_type));
}

}  // namespace treerecon::io
