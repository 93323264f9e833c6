#include "io/ply_format.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <limits>

#include "treerecon/core/error.h"

namespace treerecon::io::ply {

std::size_t type_size(Type t) noexcept {
  switch (t) {
    case Type::Int8:
    case Type::UInt8: return 1;
    case Type::Int16:
    case Type::UInt16: return 2;
    case Type::Int32:
    case Type::UInt32:
    case Type::Float32: return 4;
    case Type::Float64: return 8;
  }
  return 0;
}

const char* type_name(Type t) noexcept {
  switch (t) {
    case Type::Int8: return "char";
    case Type::UInt8: return "uchar";
    case Type::Int16: return "short";
    case Type::UInt16: return "ushort";
    case Type::Int32: return "int";
    case Type::UInt32: return "uint";
    case Type::Float32: return "float";
    case Type::Float64: return "double";
  }
  return "?";
}

bool is_integer(Type t) noexcept { return t != Type::Float32 && t != Type::Float64; }

namespace {

constexpr std::size_t kTypeSize[8] = {1, 1, 2, 2, 4, 4, 4, 8};

bool iequals(std::string_view a, std::string_view b) {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i) {
    const auto ca = static_cast<unsigned char>(a[i]);
    const auto cb = static_cast<unsigned char>(b[i]);
    if (std::tolower(ca) != std::tolower(cb)) return false;
  }
  return true;
}

bool parse_type(std::string_view s, Type& t) {
  struct Name {
    const char* name;
    Type type;
  };
  static constexpr Name names[] = {
      {"char", Type::Int8},     {"int8", Type::Int8},       {"uchar", Type::UInt8},   {"uint8", Type::UInt8},
      {"short", Type::Int16},   {"int16", Type::Int16},     {"ushort", Type::UInt16}, {"uint16", Type::UInt16},
      {"int", Type::Int32},     {"int32", Type::Int32},     {"uint", Type::UInt32},   {"uint32", Type::UInt32},
      {"float", Type::Float32}, {"float32", Type::Float32}, {"double", Type::Float64}, {"float64", Type::Float64},
  };
  for (const auto& n : names) {
    if (s == n.name) {
      t = n.type;
      return true;
    }
  }
  return false;
}

std::vector<std::string_view> split_words(std::string_view line) {
  std::vector<std::string_view> words;
  std::size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && (line[i] == ' ' || line[i] == '\t')) ++i;
    const std::size_t start = i;
    while (i < line.size() && line[i] != ' ' && line[i] != '\t') ++i;
    if (i > start) words.push_back(line.substr(start, i - start));
  }
  return words;
}

std::string quote(std::string_view s) {
  std::string out = "'";
  for (char c : s.substr(0, 40)) out += (static_cast<unsigned char>(c) < 32 || static_cast<unsigned char>(c) > 126) ? '?' : c;
  if (s.size() > 40) out += "...";
  return out + "'";
}

template <class T>
[[gnu::always_inline]] inline T load_raw(const std::uint8_t* p, bool swap) {
  if constexpr (sizeof(T) == 1) {
    T v;
    std::memcpy(&v, p, 1);
    return v;
  } else {
    using U = std::conditional_t<sizeof(T) == 2, std::uint16_t,
                                 std::conditional_t<sizeof(T) == 4, std::uint32_t, std::uint64_t>>;
    U u;
    std::memcpy(&u, p, sizeof(U));
    if (swap) {
      if constexpr (sizeof(U) == 2) u = __builtin_bswap16(u);
      if constexpr (sizeof(U) == 4) u = __builtin_bswap32(u);
      if constexpr (sizeof(U) == 8) u = __builtin_bswap64(u);
    }
    return std::bit_cast<T>(u);
  }
}

[[gnu::always_inline]] inline double load(const std::uint8_t* p, Type t, bool swap) {
  switch (t) {
    case Type::Int8: return load_raw<std::int8_t>(p, swap);
    case Type::UInt8: return load_raw<std::uint8_t>(p, swap);
    case Type::Int16: return load_raw<std::int16_t>(p, swap);
    case Type::UInt16: return load_raw<std::uint16_t>(p, swap);
    case Type::Int32: return load_raw<std::int32_t>(p, swap);
    case Type::UInt32: return load_raw<std::uint32_t>(p, swap);
    case Type::Float32: return static_cast<double>(load_raw<float>(p, swap));
    case Type::Float64: return load_raw<double>(p, swap);
  }
  return 0.0;
}

}  // namespace

int Element::find(std::string_view property_name) const {
  for (std::size_t i = 0; i < properties.size(); ++i) {
    if (iequals(properties[i].name, property_name)) return static_cast<int>(i);
  }
  return -1;
}

std::size_t Element::fixed_record_size() const {
  std::size_t n = 0;
  for (const auto& p : properties) {
    if (p.is_list) return 0;
    n += type_size(p.type);
  }
  return n;
}

int Header::find(std::string_view element_name) const {
  for (std::size_t i = 0; i < elements.size(); ++i) {
    if (iequals(elements[i].name, element_name)) return static_cast<int>(i);
  }
  return -1;
}

Header parse_header(const std::uint8_t* data, std::size_t size, const std::string& source) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  if (size == 0) throw InputError(source, "empty file");
  if (text.substr(0, 3) != "ply" || (size > 3 && text[3] != '\n' && text[3] != '\r')) {
    throw InputError(source, "not a PLY file (it does not start with the line 'ply')");
  }
  Header h;
  bool have_format = false;
  std::size_t pos = 0;
  std::size_t line_no = 0;
  while (true) {
    if (pos >= size) throw InputError(source, "PLY header has no end_header line");
    const std::size_t eol = text.find('\n', pos);
    if (eol == std::string_view::npos) throw InputError(source, "PLY header has no end_header line");
    std::string_view line = text.substr(pos, eol - pos);
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    pos = eol + 1;
    ++line_no;
    const std::string where = "header line " + std::to_string(line_no) + ": ";
    if (line_no == 1) continue;  // "ply"
    const auto words = split_words(line);
    if (words.empty()) continue;
    const std::string_view key = words[0];
    if (key == "end_header") {
      if (!have_format) throw InputError(source, where + "end_header before any format line");
      h.data_offset = pos;
      return h;
    }
    if (key == "comment") {
      const std::size_t at = line.find("comment") + 7;
      std::string_view rest = line.substr(at);
      while (!rest.empty() && (rest.front() == ' ' || rest.front() == '\t')) rest.remove_prefix(1);
      h.comments.emplace_back(rest);
    } else if (key == "obj_info") {
      const std::size_t at = line.find("obj_info") + 8;
      std::string_view rest = line.substr(at);
      while (!rest.empty() && (rest.front() == ' ' || rest.front() == '\t')) rest.remove_prefix(1);
      h.obj_info.emplace_back(rest);
    } else if (key == "format") {
      if (words.size() < 2) throw InputError(source, where + "format line without a format");
      if (words[1] == "ascii") {
        h.encoding = Encoding::Ascii;
      } else if (words[1] == "binary_little_endian") {
        h.encoding = Encoding::BinaryLittleEndian;
      } else if (words[1] == "binary_big_endian") {
        h.encoding = Encoding::BinaryBigEndian;
      } else {
        throw InputError(source, where + "unknown format " + quote(words[1]) +
                                     " (expected ascii, binary_little_endian or binary_big_endian)");
      }
      have_format = true;
    } else if (key == "element") {
      if (words.size() != 3) throw InputError(source, where + "expected 'element <name> <count>'");
      Element e;
      e.name = std::string(words[1]);
      const auto w = words[2];
      const auto r = std::from_chars(w.data(), w.data() + w.size(), e.count);
      if (r.ec != std::errc() || r.ptr != w.data() + w.size()) {
        throw InputError(source, where + "element " + e.name + " has a bad count " + quote(w));
      }
      h.elements.push_back(std::move(e));
    } else if (key == "property") {
      if (h.elements.empty()) throw InputError(source, where + "property before any element");
      Property p;
      Element& e = h.elements.back();
      if (words.size() >= 2 && words[1] == "list") {
        if (words.size() != 5) throw InputError(source, where + "expected 'property list <count type> <type> <name>'");
        p.is_list = true;
        if (!parse_type(words[2], p.count_type) || !parse_type(words[3], p.type)) {
          throw InputError(source, where + "unknown property type in " + quote(line));
        }
        if (!is_integer(p.count_type)) {
          throw InputError(source, where + "list count type must be an integer type, not " + std::string(words[2]));
        }
        p.name = std::string(words[4]);
      } else {
        if (words.size() != 3) throw InputError(source, where + "expected 'property <type> <name>'");
        if (!parse_type(words[1], p.type)) {
          throw InputError(source, where + "unknown property type " + quote(words[1]));
        }
        p.name = std::string(words[2]);
      }
      e.properties.push_back(std::move(p));
    } else {
      throw InputError(source, where + "unknown keyword " + quote(key));
    }
  }
}

Reader::Reader(const std::uint8_t* data, std::size_t size, std::string source)
    : header_(parse_header(data, size, source)), source_(std::move(source)), data_(data), size_(size) {
  pos_ = header_.data_offset;
  for (const auto& e : header_.elements) fixed_size_.push_back(header_.encoding == Encoding::Ascii ? 0 : e.fixed_record_size());
  std::size_t newlines = 0;
  for (std::size_t i = 0; i < pos_; ++i) newlines += data_[i] == '\n';
  line_ = newlines + 1;
}

std::span<const double> Reader::list(std::size_t property) const noexcept { return lists_[property]; }

std::uint64_t Reader::reservable() const noexcept {
  if (element_ < 0) return 0;
  const Element& e = header_.elements[static_cast<std::size_t>(element_)];
  const std::uint64_t left = e.count - record_;
  const std::size_t remaining = size_ - pos_;
  std::size_t per_record = 0;
  if (header_.encoding == Encoding::Ascii) {
    per_record = 2 * e.properties.size();  // at least "0 " per value
  } else {
    for (const auto& p : e.properties) per_record += p.is_list ? type_size(p.count_type) : type_size(p.type);
  }
  if (per_record == 0) return 0;
  return std::min<std::uint64_t>(left, remaining / per_record + 1);
}

void Reader::seek_element(std::size_t index) {
  if (index >= header_.elements.size()) throw InputError(source_, "no such PLY element");
  if (element_ >= 0 && index < static_cast<std::size_t>(element_)) {
    throw InternalError("ply::Reader", "elements must be read in file order");
  }
  if (element_ < 0) element_ = 0, record_ = 0, checked_fixed_ = false;
  while (static_cast<std::size_t>(element_) < index) {
    skip_current_element();
    ++element_;
    record_ = 0;
    checked_fixed_ = false;
  }
  const Element& e = header_.elements[index];
  scalars_.assign(e.properties.size(), 0.0);
  lists_.assign(e.properties.size(), {});
}

void Reader::skip_current_element() {
  const Element& e = header_.elements[static_cast<std::size_t>(element_)];
  if (e.properties.empty()) {
    record_ = e.count;
    return;
  }
  if (header_.encoding != Encoding::Ascii) {
    const std::size_t rec = e.fixed_record_size();
    if (rec > 0) {
      const std::uint64_t left = e.count - record_;
      if (left > (size_ - pos_) / rec) fail_truncated();
      pos_ += static_cast<std::size_t>(left * rec);
      record_ = e.count;
      return;
    }
  }
  scalars_.assign(e.properties.size(), 0.0);
  lists_.assign(e.properties.size(), {});
  while (next_record()) {
  }
}

void Reader::fail_truncated() const {
  const Element& e = header_.elements[static_cast<std::size_t>(element_)];
  const std::size_t rec = header_.encoding == Encoding::Ascii ? 0 : e.fixed_record_size();
  std::string msg = "truncated: the header promises " + std::to_string(e.count) + " " + e.name + " records";
  if (rec > 0) {
    const std::uint64_t present = record_ + (size_ - pos_) / rec;
    msg += " (" + std::to_string(rec) + " bytes each) but the file holds only " + std::to_string(present);
  } else {
    msg += " but the file ends in " + e.name + " " + std::to_string(record_);
  }
  throw InputError(source_, msg);
}

bool Reader::next_record() {
  if (element_ < 0) throw InternalError("ply::Reader", "next_record before seek_element");
  const Element& e = header_.elements[static_cast<std::size_t>(element_)];
  if (record_ >= e.count) return false;
  if (e.properties.empty()) {
    ++record_;
    return true;
  }
  if (header_.encoding == Encoding::Ascii) {
    decode_ascii_record();
  } else {
    decode_binary_record();
  }
  ++record_;
  return true;
}

void Reader::decode_binary_record() {
  const Element& e = header_.elements[static_cast<std::size_t>(element_)];
  const bool swap = header_.encoding == Encoding::BinaryBigEndian;
  const std::size_t rec = fixed_size_[static_cast<std::size_t>(element_)];
  if (rec > 0) {
    // Fixed-size records: one bounds check for the whole element.
    if (!checked_fixed_) {
      if (e.count - record_ > (size_ - pos_) / rec) fail_truncated();
      checked_fixed_ = true;
    }
    const std::uint8_t* p = data_ + pos_;
    const std::size_t np = e.properties.size();
    double* out = scalars_.data();
    if (swap) {
      for (std::size_t i = 0; i < np; ++i) {
        const Type t = e.properties[i].type;
        out[i] = load(p, t, true);
        p += kTypeSize[static_cast<int>(t)];
      }
    } else {
      for (std::size_t i = 0; i < np; ++i) {
        const Type t = e.properties[i].type;
        out[i] = load(p, t, false);
        p += kTypeSize[static_cast<int>(t)];
      }
    }
    pos_ += rec;
    return;
  }
  for (std::size_t i = 0; i < e.properties.size(); ++i) {
    const Property& prop = e.properties[i];
    if (!prop.is_list) {
      const std::size_t n = type_size(prop.type);
      if (size_ - pos_ < n) fail_truncated();
      scalars_[i] = load(data_ + pos_, prop.type, swap);
      pos_ += n;
      continue;
    }
    const std::size_t cn = type_size(prop.count_type);
    if (size_ - pos_ < cn) fail_truncated();
    const double count = load(data_ + pos_, prop.count_type, swap);
    pos_ += cn;
    if (count < 0) {
      throw InputError(source_, e.name + " " + std::to_string(record_) + ": list " + prop.name +
                                    " has a negative length " + std::to_string(static_cast<long long>(count)));
    }
    const std::size_t vn = type_size(prop.type);
    const auto len = static_cast<std::uint64_t>(count);
    if (len > (size_ - pos_) / vn) {
      throw InputError(source_, e.name + " " + std::to_string(record_) + ": list " + prop.name + " claims " +
                                    std::to_string(len) + " entries, more than the rest of the file holds");
    }
    auto& values = lists_[i];
    values.resize(static_cast<std::size_t>(len));
    for (std::size_t k = 0; k < values.size(); ++k) values[k] = load(data_ + pos_ + k * vn, prop.type, swap);
    pos_ += static_cast<std::size_t>(len) * vn;
    scalars_[i] = count;
  }
}

double Reader::ascii_number(const Property& p, bool is_count) {
  const Element& e = header_.elements[static_cast<std::size_t>(element_)];
  // Skip whitespace (counting lines).
  while (pos_ < size_) {
    const char c = static_cast<char>(data_[pos_]);
    if (c == '\n') {
      ++line_;
    } else if (c != ' ' && c != '\t' && c != '\r') {
      break;
    }
    ++pos_;
  }
  if (pos_ >= size_) fail_truncated();
  const char* begin = reinterpret_cast<const char*>(data_ + pos_);
  const char* end = reinterpret_cast<const char*>(data_ + size_);
  const char* first = begin;
  if (*first == '+') ++first;
  double v = 0;
  const auto r = std::from_chars(first, end, v);
  const char* stop = r.ptr;
  const bool separated = stop == end || *stop == ' ' || *stop == '\t' || *stop == '\n' || *stop == '\r';
  if (r.ec == std::errc::result_out_of_range) {
    v = std::numeric_limits<double>::infinity();
  }
  if ((r.ec != std::errc() && r.ec != std::errc::result_out_of_range) || !separated) {
    const char* tok_end = begin;
    while (tok_end < end && *tok_end != ' ' && *tok_end != '\t' && *tok_end != '\n' && *tok_end != '\r') ++tok_end;
    throw InputError(source_, "line " + std::to_string(line_) + ": " + e.name + " " + std::to_string(record_) +
                                  ", property " + p.name + ": " + quote(std::string_view(begin, static_cast<std::size_t>(tok_end - begin))) +
                                  " is not a number");
  }
  if (is_count && (v < 0 || v != std::floor(v) || !std::isfinite(v))) {
    throw InputError(source_, "line " + std::to_string(line_) + ": " + e.name + " " + std::to_string(record_) +
                                  ": list " + p.name + " has a bad length " +
                                  quote(std::string_view(begin, static_cast<std::size_t>(stop - begin))));
  }
  pos_ = static_cast<std::size_t>(reinterpret_cast<const std::uint8_t*>(stop) - data_);
  return v;
}

void Reader::decode_ascii_record() {
  const Element& e = header_.elements[static_cast<std::size_t>(element_)];
  for (std::size_t i = 0; i < e.properties.size(); ++i) {
    const Property& prop = e.properties[i];
    if (!prop.is_list) {
      scalars_[i] = ascii_number(prop, false);
      continue;
    }
    const double count = ascii_number(prop, true);
    // Each entry takes at least two bytes ("0 "), so this bound rejects lying counts early.
    if (count > static_cast<double>(size_ - pos_)) {
      throw InputError(source_, "line " + std::to_string(line_) + ": " + e.name + " " + std::to_string(record_) +
                                    ": list " + prop.name + " claims " + std::to_string(static_cast<std::uint64_t>(std::min(count, 1e18))) +
                                    " entries, more than the rest of the file holds");
    }
    auto& values = lists_[i];
    values.resize(static_cast<std::size_t>(count));
    for (auto& v : values) v = ascii_number(prop, false);
    scalars_[i] = count;
  }
}

void BinaryWriter::text(std::string_view s) {
  buffer_.append(s);
  if (buffer_.size() >= kChunk) flush();
}

void BinaryWriter::flush() {
  out_.write(buffer_.data(), static_cast<std::streamsize>(buffer_.size()));
  buffer_.clear();
}

}  // namespace treerecon::io::ply
