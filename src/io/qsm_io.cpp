#include "treerecon/io/qsm_io.h"

#include <charconv>
#include <cmath>
#include <fstream>
#include <sstream>

#include "number_text.h"
#include "treerecon/core/error.h"
#include "treerecon/core/file.h"

namespace treerecon {
namespace {

constexpr const char* kHeader =
    "radius,length,start_x,start_y,start_z,axis_x,axis_y,axis_z,parent,extension,branch,"
    "branch_order,position_in_branch,mad,SurfCov,added,UnmodRadius";
constexpr int kColumns = 17;

void append_value(std::string& line, double v) {
  if (std::isnan(v))
    line += "NaN";
  else
    io::append_number(line, v);
}

double parse_field(std::string_view field, const std::string& path, std::size_t line_no, int column) {
  while (!field.empty() && (field.front() == ' ' || field.front() == '\t')) field.remove_prefix(1);
  while (!field.empty() && (field.back() == ' ' || field.back() == '\t' || field.back() == '\r')) field.remove_suffix(1);
  if (field == "NaN" || field == "nan" || field == "NA") return std::numeric_limits<double>::quiet_NaN();
  double v = 0.0;
  const auto r = std::from_chars(field.data(), field.data() + field.size(), v);
  if (r.ec != std::errc() || r.ptr != field.data() + field.size())
    throw InputError(path, "line " + std::to_string(line_no) + ", column " + std::to_string(column + 1) +
                               ": not a number: '" + std::string(field) + "'");
  return v;
}

int parse_index(double v, const std::string& path, std::size_t line_no, const char* what) {
  if (!std::isfinite(v) || v < 0.0 || v != std::floor(v) || v > 1e9)
    throw InputError(path, "line " + std::to_string(line_no) + ": " + what + " must be a whole number >= 0");
  return static_cast<int>(v);
}

}  // namespace

void write_qsm(const std::string& path, const CylinderModel& model) {
  write_file_atomically(path, [&](std::ostream& out) {
    std::string line;
    out << kHeader << '\n';
    for (const QsmCylinder& c : model.cylinders()) {
      line.clear();
      const double values[] = {c.radius, c.length, c.start.x(), c.start.y(), c.start.z(),
                               c.axis.x(), c.axis.y(), c.axis.z()};
      for (double v : values) {
        append_value(line, v);
        line += ',';
      }
      const int ints[] = {c.parent + 1, c.extension + 1, c.branch + 1, c.branch_order, c.position_in_branch + 1};
      for (int v : ints) {
        io::append_number(line, v);
        line += ',';
      }
      append_value(line, c.mad);
      line += ',';
      append_value(line, c.surface_coverage);
      line += ',';
      line += c.added ? '1' : '0';
      line += ',';
      append_value(line, c.unmodified_radius);
      line += '\n';
      out << line;
    }
  });
}

CylinderModel read_qsm(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw IoError(path, "cannot open for reading");
  std::vector<QsmCylinder> cylinders;
  std::string line;
  std::size_t line_no = 0;
  bool header_seen = false;
  while (std::getline(in, line)) {
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.find_first_not_of(" \t") == std::string::npos || line[0] == '#') continue;
    if (!header_seen) {
      header_seen = true;
      if (line.rfind("radius", 0) == 0) continue;  // the header row
    }
    std::vector<std::string_view> fields;
    std::string_view rest(line);
    const char sep = rest.find(',') != std::string_view::npos ? ',' : '\t';
    for (;;) {
      const std::size_t k = rest.find(sep);
      fields.push_back(rest.substr(0, k));
      if (k == std::string_view::npos) break;
      rest.remove_prefix(k + 1);
    }
    // TreeQSM's own export has 13 or 14 columns (no added/UnmodRadius); accept 13..17.
    if (fields.size() < 13 || fields.size() > kColumns)
      throw InputError(path, "line " + std::to_string(line_no) + ": expected " + std::to_string(kColumns) +
                                 " columns, found " + std::to_string(fields.size()));
    double v[kColumns];
    for (int k = 0; k < kColumns; ++k)
      v[k] = k < static_cast<int>(fields.size()) ? parse_field(fields[static_cast<std::size_t>(k)], path, line_no, k)
                                                 : std::numeric_limits<double>::quiet_NaN();
    QsmCylinder c;
    c.radius = v[0];
    c.length = v[1];
    c.start = {v[2], v[3], v[4]};
    c.axis = {v[5], v[6], v[7]};
    c.parent = parse_index(v[8], path, line_no, "parent") - 1;
    c.extension = parse_index(v[9], path, line_no, "extension") - 1;
    c.branch = parse_index(v[10], path, line_no, "branch") - 1;
    c.branch_order = parse_index(v[11], path, line_no, "branch_order");
    c.position_in_branch = parse_index(v[12], path, line_no, "position_in_branch") - 1;
    c.mad = v[13];
    c.surface_coverage = v[14];
    c.added = std::isfinite(v[15]) && v[15] != 0.0;
    c.unmodified_radius = v[16];
    if (c.branch < 0) throw InputError(path, "line " + std::to_string(line_no) + ": branch must be >= 1");
    if (c.position_in_branch < 0) c.position_in_branch = 0;
    cylinders.push_back(c);
  }
  if (in.bad()) throw IoError(path, "read failed");
  if (cylinders.empty()) throw InputError(path, "no cylinders");
  CylinderModel model(std::move(cylinders));
  model.validate(path);
  return model;
}

std::string tree_summary_path(const std::string& qsm_path) {
  const std::size_t slash = qsm_path.find_last_of('/');
  const std::size_t dot = qsm_path.find_last_of('.');
  if (dot == std::string::npos || (slash != std::string::npos && dot < slash)) return qsm_path + "_tree.csv";
  return qsm_path.substr(0, dot) + "_tree.csv";
}

void write_tree_summary(const std::string& path, const TreeSummary& s) {
  write_file_atomically(path, [&](std::ostream& out) {
    std::string text = "quantity,value\n";
    auto row = [&](const char* name, double v) {
      text += name;
      text += ',';
      append_value(text, v);
      text += '\n';
    };
    row("total_volume_m3", s.total_volume);
    row("trunk_volume_m3", s.trunk_volume);
    row("branch_volume_m3", s.branch_volume);
    row("tree_height_m", s.height);
    row("trunk_length_m", s.trunk_length);
    row("branch_length_m", s.branch_length);
    row("number_of_branches", s.branch_count);
    row("max_branch_order", s.max_branch_order);
    row("total_area_m2", s.total_area);
    row("dbh_m", s.dbh);
    for (std::size_t k = 0; k < s.volume_by_order.size(); ++k) {
      const std::string name = "volume_order_" + std::to_string(k) + "_m3";
      row(name.c_str(), s.volume_by_order[k]);
    }
    // Appended after the per-order rows so the earlier rows keep their places.
    row("crown_base_height_m", s.crown_base_height);
    row("crown_projection_area_convex_m2", s.crown_projection_area_convex);
    row("crown_projection_area_concave_m2", s.crown_projection_area_concave);
    row("crown_diameter_mean_m", s.crown_diameter_mean);
    row("crown_volume_m3", s.crown_volume);
    out << text;
  });
}

}  // namespace treerecon
