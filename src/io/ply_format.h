#pragma once
// PLY (Stanford polygon format, http://paulbourke.net/dataformats/ply/) header parser and
// element decoder, shared by the point-cloud, mesh and skeleton readers. Internal to io.
//
// Reading works on the whole file in memory: the header is parsed once, then elements are
// decoded in file order, record by record, into doubles (every PLY type fits a double
// exactly). Binary records are decoded with memcpy + byte swap; every read is bounds-checked,
// so a header that promises more data than the file holds is reported, never read past.
#include <bit>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <ostream>
#include <span>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

namespace treerecon::io::ply {

static_assert(std::endian::native == std::endian::little, "the PLY/LAS code assumes a little-endian host");

enum class Encoding : std::uint8_t { Ascii, BinaryLittleEndian, BinaryBigEndian };
enum class Type : std::uint8_t { Int8, UInt8, Int16, UInt16, Int32, UInt32, Float32, Float64 };

std::size_t type_size(Type t) noexcept;
// Canonical PLY name: char uchar short ushort int uint float double.
const char* type_name(Type t) noexcept;
bool is_integer(Type t) noexcept;

struct Property {
  std::string name;
  Type type = Type::Float32;  // value type (of the list entries for a list)
  bool is_list = false;
  Type count_type = Type::UInt8;  // lists only
};

struct Element {
  std::string name;
  std::uint64_t count = 0;
  std::vector<Property> properties;

  // Index of the property with this name (ASCII case-insensitive), or -1.
  int find(std::string_view property_name) const;
  // Bytes per record when binary and without list properties, else 0.
  std::size_t fixed_record_size() const;
};

struct Header {
  Encoding encoding = Encoding::Ascii;
  std::vector<Element> elements;
  std::vector<std::string> comments;
  std::vector<std::string> obj_info;
  std::size_t data_offset = 0;  // first byte after end_header's newline

  // Index of the element with this name (ASCII case-insensitive), or -1.
  int find(std::string_view element_name) const;
};

// Parses the header; throws InputError(source, ...) naming the line at fault.
Header parse_header(const std::uint8_t* data, std::size_t size, const std::string& source);

// Decodes element data in file order. Usage:
//   Reader r(data, size, name);
//   r.seek_element(k);            // skips (and checks) the elements before k
//   while (r.next_record()) { r.value(p); r.list(q); }
class Reader {
 public:
  Reader(const std::uint8_t* data, std::size_t size, std::string source);

  const Header& header() const noexcept { return header_; }
  const std::string& source() const noexcept { return source_; }

  // Positions the reader at the first record of element `index`. Indices must not decrease.
  void seek_element(std::size_t index);
  // Decodes the next record of the current element; false after the last one.
  bool next_record();
  // The record just decoded: its index, scalar property values and list values.
  std::uint64_t record_index() const noexcept { return record_ - 1; }
  double value(std::size_t property) const noexcept { return scalars_[property]; }
  std::span<const double> list(std::size_t property) const noexcept;

  // How many records of the current element can possibly be in the rest of the file
  // (min of the promised count and what the remaining bytes can hold), to bound reserve().
  std::uint64_t reservable() const noexcept;

 private:
  void skip_current_element();
  void decode_binary_record();
  void decode_ascii_record();
  double ascii_number(const Property& p, bool is_count);
  [[noreturn]] void fail_truncated() const;

  Header header_;
  std::string source_;
  const std::uint8_t* data_;
  std::size_t size_;
  std::size_t pos_ = 0;
  std::size_t line_ = 1;      // ASCII: line of pos_
  int element_ = -1;          // current element index
  std::uint64_t record_ = 0;  // records decoded in the current element
  bool checked_fixed_ = false;
  std::vector<std::size_t> fixed_size_;  // per element: binary record size without lists, else 0
  std::vector<double> scalars_;
  std::vector<std::vector<double>> lists_;
};

// Writes binary little-endian PLY data through a buffer.
class BinaryWriter {
 public:
  explicit BinaryWriter(std::ostream& out) : out_(out) { buffer_.reserve(kChunk + 64); }
  ~BinaryWriter() = default;
  BinaryWriter(const BinaryWriter&) = delete;
  BinaryWriter& operator=(const BinaryWriter&) = delete;

  template <class T>
  void put(T v) {
    static_assert(std::is_arithmetic_v<T>);
    const std::size_t n = buffer_.size();
    buffer_.resize(n + sizeof(T));
    std::memcpy(buffer_.data() + n, &v, sizeof(T));  // x86/ARM hosts are little endian
    if (buffer_.size() >= kChunk) flush();
  }
  void text(std::string_view s);
  void flush();

 private:
  static constexpr std::size_t kChunk = 1 << 20;
  std::ostream& out_;
  std::string buffer_;
};

}  // namespace treerecon::io::ply
