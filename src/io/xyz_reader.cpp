// XYZ-style text point clouds (.xyz .txt .asc .csv).
//
// Layout: one point per line, numbers separated by spaces/tabs, commas or semicolons (chosen
// from the first data line). Blank lines and lines starting with '#' are skipped. The first
// non-blank line is a header when it starts with "//" or its first token is not a number;
// columns it names (x y z, nx ny nz, r g b / red green blue, intensity; case-insensitive) are
// used. Without a header: columns 1-3 are x y z; when the first data line has exactly 6
// columns and columns 4-6 are integers in 0..255 they are r g b. Extra columns are ignored.
// A first line holding a single integer (a point count, as in Leica .pts) is skipped.
#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstring>
#include <optional>

#include "io/mapped_file.h"
#include "io/readers.h"
#include "treerecon/core/error.h"
#include "treerecon/core/file.h"
#include "treerecon/io/point_cloud_io.h"

namespace treerecon {
namespace io {

namespace {

struct Line {
  const char* begin;
  const char* end;
};

bool is_blank(char c) { return c == ' ' || c == '\t'; }

std::string quote(std::string_view s) {
  std::string out = "'";
  for (char c : s.substr(0, 40)) out += (static_cast<unsigned char>(c) < 32 || static_cast<unsigned char>(c) > 126) ? '?' : c;
  if (s.size() > 40) out += "...";
  return out + "'";
}

// Splits a line into tokens at blanks and `sep` (runs of blanks count as one separator).
std::vector<std::string_view> tokens(Line line, char sep) {
  std::vector<std::string_view> out;
  const char* p = line.begin;
  while (p < line.end) {
    while (p < line.end && is_blank(*p)) ++p;
    if (p >= line.end) break;
    const char* start = p;
    while (p < line.end && !is_blank(*p) && *p != sep) ++p;
    out.emplace_back(start, static_cast<std::size_t>(p - start));
    while (p < line.end && is_blank(*p)) ++p;
    if (p < line.end && *p == sep) ++p;
  }
  return out;
}

bool parse_number(std::string_view t, double& v) {
  const char* b = t.data();
  const char* e = b + t.size();
  if (b < e && *b == '+') ++b;
  const auto r = std::from_chars(b, e, v);
  if (r.ec == std::errc::result_out_of_range) {
    v = (b < e && *b == '-') ? -HUGE_VAL : HUGE_VAL;
    return r.ptr == e;
  }
  return r.ec == std::errc() && r.ptr == e;
}

std::string lower(std::string_view s) {
  std::string out(s);
  for (auto& c : out) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  // Strip quotes and a leading "//" (CloudCompare writes "//X,Y,Z").
  out.erase(std::remove(out.begin(), out.end(), '"'), out.end());
  out.erase(std::remove(out.begin(), out.end(), '\''), out.end());
  while (!out.empty() && out.front() == '/') out.erase(out.begin());
  return out;
}

struct Columns {
  int x = 0, y = 1, z = 2;
  int nx = -1, ny = -1, nz = -1;
  int r = -1, g = -1, b = -1;
  int intensity = -1;
  int max() const { return std::max({x, y, z, nx, ny, nz, r, g, b, intensity}); }
};

Columns columns_from_header(const std::vector<std::string_view>& names, const std::string& source) {
  Columns c;
  c.x = c.y = c.z = -1;
  for (std::size_t i = 0; i < names.size(); ++i) {
    const std::string n = lower(names[i]);
    const int k = static_cast<int>(i);
    auto set = [&](int& slot) {
      if (slot < 0) slot = k;
    };
    if (n == "x") set(c.x);
    else if (n == "y") set(c.y);
    else if (n == "z") set(c.z);
    else if (n == "nx" || n == "normal_x" || n == "normalx") set(c.nx);
    else if (n == "ny" || n == "normal_y" || n == "normaly") set(c.ny);
    else if (n == "nz" || n == "normal_z" || n == "normalz") set(c.nz);
    else if (n == "r" || n == "red") set(c.r);
    else if (n == "g" || n == "green") set(c.g);
    else if (n == "b" || n == "blue") set(c.b);
    else if (n == "intensity" || n == "i" || n == "scalar_intensity") set(c.intensity);
  }
  const int named = (c.x >= 0) + (c.y >= 0) + (c.z >= 0);
  if (named == 0) {
    c.x = 0, c.y = 1, c.z = 2;  // header with other names: position in columns 1-3
  } else if (named < 3) {
    throw InputError(source, std::string("header line names only some of the x, y, z columns (missing ") +
                                 (c.x < 0 ? "x" : c.y < 0 ? "y" : "z") + ")");
  }
  if (c.nx < 0 || c.ny < 0 || c.nz < 0) c.nx = c.ny = c.nz = -1;
  if (c.r < 0 || c.g < 0 || c.b < 0) c.r = c.g = c.b = -1;
  return c;
}

std::uint8_t to_u8(double v) {
  v = std::round(v);
  if (!(v > 0)) return 0;
  return v >= 255 ? 255 : static_cast<std::uint8_t>(v);
}

std::string nonfinite(double v) { return std::isnan(v) ? "nan" : v > 0 ? "inf" : "-inf"; }

}  // namespace

PointCloud parse_xyz_point_cloud(const std::uint8_t* data, std::size_t size, const std::string& source,
                                 const ReadOptions& options, ReadStats* stats) {
  const char* p = reinterpret_cast<const char*>(data);
  const char* const end = p + size;
  std::size_t line_no = 0;

  auto next_line = [&](Line& line) {
    while (p < end) {
      const char* nl = static_cast<const char*>(std::memchr(p, '\n', static_cast<std::size_t>(end - p)));
      const char* le = nl ? nl : end;
      line = {p, le};
      p = nl ? nl + 1 : end;
      ++line_no;
      if (line.end > line.begin && line.end[-1] == '\r') --line.end;
      while (line.begin < line.end && is_blank(*line.begin)) ++line.begin;
      if (line.begin == line.end || *line.begin == '#') continue;
      return true;
    }
    return false;
  };

  Line line{};
  if (!next_line(line)) throw InputError(source, "no points (the file is empty or holds only comments)");

  // Separator from the first line that is not a header.
  auto pick_sep = [](Line l) {
    if (std::memchr(l.begin, ',', static_cast<std::size_t>(l.end - l.begin))) return ',';
    if (std::memchr(l.begin, ';', static_cast<std::size_t>(l.end - l.begin))) return ';';
    return ' ';
  };
  // A lone integer on the first line is a point count (Leica .pts style): skip it.
  if (const auto first = tokens(line, ' '); first.size() == 1) {
    double v;
    if (parse_number(first[0], v) && v >= 0 && v == std::floor(v)) {
      if (!next_line(line)) throw InputError(source, "no points (the file holds only a point count line)");
    }
  }
  Columns cols;
  bool header = line.end - line.begin >= 2 && line.begin[0] == '/' && line.begin[1] == '/';
  if (!header) {
    // Data lines start with a number (x); a header starts with a name. Later text columns
    // (labels) do not make a header.
    const auto first = tokens(line, pick_sep(line));
    double v;
    header = !first.empty() && !parse_number(first[0], v);
  }
  if (header) {
    // The header may use a different separator than the data; split it at any of them.
    std::vector<std::string_view> names;
    for (auto t : tokens(line, ',')) {
      for (auto u : tokens({t.data(), t.data() + t.size()}, ';')) names.push_back(u);
    }
    cols = columns_from_header(names, source);
    if (!next_line(line)) throw InputError(source, "no points (the file holds only a header line)");
  }
  // Decimal commas (European locale exports): "1,5;2,25;3" or "1,5 2,25 3". Detected on the
  // first data line: a ';' next to a ',', or blanks inside a comma-separated field. Each line
  // is then copied with ',' -> '.' before parsing (only in this mode).
  const bool decimal_comma = [&] {
    const std::string_view l(line.begin, static_cast<std::size_t>(line.end - line.begin));
    if (l.find(',') == std::string_view::npos) return false;
    if (l.find(';') != std::string_view::npos) return true;
    std::string_view rest = l;
    for (;;) {
      const std::size_t k = rest.find(',');
      std::string_view field = rest.substr(0, k);
      while (!field.empty() && is_blank(field.front())) field.remove_prefix(1);
      while (!field.empty() && is_blank(field.back())) field.remove_suffix(1);
      if (field.find_first_of(" \t") != std::string_view::npos) return true;
      if (k == std::string_view::npos) return false;
      rest.remove_prefix(k + 1);
    }
  }();
  std::string comma_line;
  auto to_decimal_point = [&](Line& l) {
    comma_line.assign(l.begin, l.end);
    for (char& c : comma_line)
      if (c == ',') c = '.';
    l = {comma_line.data(), comma_line.data() + comma_line.size()};
  };
  const char* const first_data = line.begin;  // in the file (line may move to comma_line)
  if (decimal_comma) to_decimal_point(line);
  const char sep = pick_sep(line);
  if (!header) {
    const auto first = tokens(line, sep);
    if (first.size() == 6) {
      bool rgb = true;
      for (std::size_t i = 3; i < 6; ++i) {
        double v;
        if (!parse_number(first[i], v) || v != std::floor(v) || v < 0 || v > 255) rgb = false;
      }
      if (rgb) cols.r = 3, cols.g = 4, cols.b = 5;
    }
  }
  const int max_col = cols.max();
  const int needed = max_col + 1;
  // Slot of each needed column in `values` (-1: skip without parsing).
  std::vector<int> used(static_cast<std::size_t>(needed), -1);
  const int slots[] = {cols.x, cols.y, cols.z, cols.nx, cols.ny, cols.nz, cols.r, cols.g, cols.b, cols.intensity};
  for (int s = 0; s < 10; ++s) {
    if (slots[s] >= 0) used[static_cast<std::size_t>(slots[s])] = s;
  }
  const bool has_normals = cols.nx >= 0;
  const bool has_colors = cols.r >= 0;
  const bool has_intensity = cols.intensity >= 0;

  PointCloud cloud;
  // ~3 numbers of >= 2 chars each per line, bounds the reserve by the bytes present.
  const std::size_t guess = static_cast<std::size_t>(end - first_data) / 24 + 1;
  cloud.reserve(guess);
  auto& pos = cloud.positions();
  if (has_normals) cloud.normals().reserve(guess);
  if (has_colors) cloud.colors().reserve(guess);
  if (has_intensity) cloud.intensity().reserve(guess);
  advise_huge_pages(pos);
  advise_huge_pages(cloud.normals());
  advise_huge_pages(cloud.colors());
  advise_huge_pages(cloud.intensity());
  bool have_origin = false;
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  std::size_t dropped = 0;
  double values[10] = {};

  bool first_line = true;
  do {
    if (decimal_comma && !first_line) to_decimal_point(line);
    first_line = false;
    const char* q = line.begin;
    for (int c = 0; c < needed; ++c) {
      if (c > 0) {
        // Separator: blanks, optionally one `sep`, blanks.
        const char* before = q;
        while (q < line.end && is_blank(*q)) ++q;
        if (sep != ' ' && q < line.end && *q == sep) {
          ++q;
          while (q < line.end && is_blank(*q)) ++q;
        } else if (q == before && q < line.end) {
          // Token did not end at a separator: text glued to a number.
          const char* ts = q;
          while (ts > line.begin && !is_blank(ts[-1]) && ts[-1] != sep) --ts;
          const char* te = q;
          while (te < line.end && !is_blank(*te) && *te != sep) ++te;
          throw InputError(source, "line " + std::to_string(line_no) + ", column " + std::to_string(c) + ": " +
                                       quote({ts, static_cast<std::size_t>(te - ts)}) + " is not a number");
        }
      }
      if (q >= line.end) {
        throw InputError(source, "line " + std::to_string(line_no) + ": expected " + std::to_string(needed) +
                                     " numbers, found " + std::to_string(c));
      }
      const int slot = used[static_cast<std::size_t>(c)];
      if (slot < 0) {
        while (q < line.end && !is_blank(*q) && *q != sep) ++q;
        continue;
      }
      const char* b = q;
      if (*b == '+') ++b;
      double v = 0;
      const auto r = std::from_chars(b, line.end, v);
      if (r.ec == std::errc::result_out_of_range) {
        v = (*b == '-') ? -HUGE_VAL : HUGE_VAL;
      } else if (r.ec != std::errc() ||
                 (r.ptr < line.end && !is_blank(*r.ptr) && *r.ptr != sep)) {
        const char* te = q;
        while (te < line.end && !is_blank(*te) && *te != sep) ++te;
        throw InputError(source, "line " + std::to_string(line_no) + ", column " + std::to_string(c + 1) + ": " +
                                     quote({q, static_cast<std::size_t>(te - q)}) + " is not a number");
      }
      values[slot] = v;
      q = r.ptr;
    }
    const Eigen::Vector3d w(values[0], values[1], values[2]);
    const bool finite = w.allFinite() && (!has_normals || (std::isfinite(values[3]) && std::isfinite(values[4]) &&
                                                          std::isfinite(values[5])));
    if (!finite) {
      if (options.drop_non_finite) {
        ++dropped;
        continue;
      }
      const bool coord = !w.allFinite();
      double bad = 0;
      for (int k = coord ? 0 : 3; k < (coord ? 3 : 6); ++k) {
        if (!std::isfinite(values[k])) {
          bad = values[k];
          break;
        }
      }
      throw InputError(source, "line " + std::to_string(line_no) + ": " + (coord ? "coordinate" : "normal") +
                                   " is not finite (" + nonfinite(bad) + ")");
    }
    if (!have_origin) {
      origin = choose_origin(w);
      cloud.set_origin(origin);
      have_origin = true;
    }
    pos.push_back((w - origin).cast<float>());
    if (!pos.back().allFinite()) {
      throw InputError(source, "line " + std::to_string(line_no) + ": coordinates too far apart for float");
    }
    if (has_normals) {
      cloud.normals().emplace_back(static_cast<float>(values[3]), static_cast<float>(values[4]),
                                   static_cast<float>(values[5]));
    }
    if (has_colors) cloud.colors().push_back({to_u8(values[6]), to_u8(values[7]), to_u8(values[8])});
    if (has_intensity) cloud.intensity().push_back(static_cast<float>(values[9]));
  } while (next_line(line));

  if (stats) stats->dropped_non_finite = dropped;
  if (cloud.empty()) {
    throw InputError(source, "no points: all " + std::to_string(dropped) + " lines have non-finite values");
  }
  return cloud;
}

}  // namespace io

PointCloud read_xyz_point_cloud(const std::string& path) {
  const io::MappedFile bytes(path);
  return io::parse_xyz_point_cloud(bytes.data(), bytes.size(), path);
}

}  // namespace treerecon
