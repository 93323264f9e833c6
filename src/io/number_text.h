#pragma once
// Shortest round-trip decimal text for numbers (std::to_chars), so text formats are exact,
// compact and locale-independent. Internal to the io module.
#include <charconv>
#include <string>
#include <system_error>

namespace treerecon::io {

template <typename T>
inline void append_number(std::string& out, T value) {
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, value);
  out.append(buf, r.ptr);
}

template <typename T>
inline std::string number_text(T value) {
  std::string s;
  append_number(s, value);
  return s;
}

// A float as the double with the same shortest text: 0.9f -> 0.9, not 0.89999997615814209.
inline double tidy(float f) {
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, f);
  double d = 0;
  std::from_chars(buf, r.ptr, d);
  return d;
}

}  // namespace treerecon::io
