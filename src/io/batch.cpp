// Batch manifests, job keys, status files and the summary (include/treerecon/io/batch.h).
#include "treerecon/io/batch.h"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include <nlohmann/json.hpp>

#include "treerecon/core/error.h"
#include "treerecon/core/file.h"

namespace treerecon {

namespace fs = std::filesystem;

namespace {

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

std::string trim(const std::string& s) {
  std::size_t a = 0, b = s.size();
  while (a < b && std::isspace(static_cast<unsigned char>(s[a]))) ++a;
  while (b > a && std::isspace(static_cast<unsigned char>(s[b - 1]))) --b;
  return s.substr(a, b - a);
}

// One CSV record (RFC 4180 quoting, on one line). Unquoted fields are trimmed.
std::vector<std::string> split_csv(const std::string& line, const std::string& file, std::size_t line_no) {
  std::vector<std::string> fields;
  std::string field;
  bool quoted = false, was_quoted = false;
  for (std::size_t i = 0; i < line.size(); ++i) {
    const char c = line[i];
    if (quoted) {
      if (c == '"' && i + 1 < line.size() && line[i + 1] == '"') {
        field += '"';
        ++i;
      } else if (c == '"') {
        quoted = false;
      } else {
        field += c;
      }
    } else if (c == '"' && trim(field).empty()) {
      quoted = was_quoted = true;
      field.clear();
    } else if (c == ',') {
      fields.push_back(was_quoted ? field : trim(field));
      field.clear();
      was_quoted = false;
    } else {
      field += c;
    }
  }
  if (quoted) throw InputError(file, "line " + std::to_string(line_no) + ": a quoted field is not closed");
  fields.push_back(was_quoted ? field : trim(field));
  return fields;
}

const std::vector<std::string>& known_columns() {
  static const std::vector<std::string> columns = {"input", "id", "kind", "species", "season", "height", "seed", "options"};
  return columns;
}
const std::vector<std::string> kPositionalColumns = {"input", "kind", "species", "height", "seed", "options"};

// Flags the batch gives every job itself (outputs, report, progress).
bool batch_owned_flag(const std::string& arg) {
  static const std::set<std::string> owned = {"-o", "--output", "--report", "--qsm", "-q", "--quiet", "--seed"};
  const std::string name = arg.substr(0, arg.find('='));
  return owned.count(name) > 0;
}

BatchJobKind kind_from_extension(const std::string& path, const std::string& file, std::size_t line_no) {
  const std::string ext = file_extension(path);
  if (ext == "las" || ext == "laz" || ext == "ply" || ext == "xyz" || ext == "txt" || ext == "asc" || ext == "pts") {
    return BatchJobKind::Scan;
  }
  if (ext == "png" || ext == "jpg" || ext == "jpeg") return BatchJobKind::Photo;
  throw InputError(file, "line " + std::to_string(line_no) + ": " + path +
                             ": cannot tell a scan from a photo by its extension; add a kind column (scan, photo or mask)");
}

bool valid_id(const std::string& id) {
  if (id.empty() || id == "." || id == "..") return false;
  return std::all_of(id.begin(), id.end(), [](char c) {
    return std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-' || c == '.';
  });
}

BatchManifest read_segment_folder(const fs::path& dir) {
  const fs::path csv = dir / "plot.csv";
  if (!fs::is_regular_file(csv)) {
    throw InputError(dir.string(), "a folder given as manifest must be the output of treerecon segment (it has no plot.csv)");
  }
  std::ifstream in(csv);
  if (!in) throw IoError(csv.string(), "cannot open");
  BatchManifest m;
  m.source = csv.string();
  std::string line;
  std::size_t line_no = 0;
  int file_column = -1;
  while (std::getline(in, line)) {
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (trim(line).empty()) continue;
    const std::vector<std::string> f = split_csv(line, m.source, line_no);
    if (file_column < 0) {
      const auto it = std::find(f.begin(), f.end(), "file");
      if (it == f.end()) throw InputError(m.source, "line " + std::to_string(line_no) + ": no 'file' column (not a plot.csv of treerecon segment)");
      file_column = static_cast<int>(it - f.begin());
      continue;
    }
    if (static_cast<int>(f.size()) <= file_column || f[static_cast<std::size_t>(file_column)].empty()) {
      throw InputError(m.source, "line " + std::to_string(line_no) + ": no file name");
    }
    BatchJob job;
    job.line = line_no;
    job.kind = BatchJobKind::Scan;
    const fs::path input = dir / f[static_cast<std::size_t>(file_column)];
    job.input = input.string();
    job.id = input.stem().string();
    m.jobs.push_back(std::move(job));
  }
  return m;
}

}  // namespace

const char* batch_job_kind_name(BatchJobKind kind) {
  switch (kind) {
    case BatchJobKind::Scan: return "scan";
    case BatchJobKind::Photo: return "photo";
    case BatchJobKind::Mask: return "mask";
  }
  return "scan";
}

BatchManifest read_batch_manifest(const std::string& path) {
  std::error_code ec;
  if (fs::is_directory(path, ec)) {
    BatchManifest m = read_segment_folder(path);
    std::set<std::string> ids;
    for (const BatchJob& j : m.jobs) {
      if (!fs::is_regular_file(j.input, ec)) throw InputError(m.source, "line " + std::to_string(j.line) + ": " + j.input + ": no such file");
      if (!ids.insert(j.id).second) throw InputError(m.source, "line " + std::to_string(j.line) + ": tree " + j.id + " twice");
    }
    return m;
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) throw IoError(path, "cannot open the manifest");
  BatchManifest m;
  m.source = path;
  const fs::path base = fs::path(path).parent_path();
  std::vector<std::string> columns;
  std::string line;
  std::size_t line_no = 0;
  std::set<std::string> ids;
  const auto at = [&](std::size_t n) { return "line " + std::to_string(n) + ": "; };
  while (std::getline(in, line)) {
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line_no == 1 && line.rfind("\xEF\xBB\xBF", 0) == 0) line.erase(0, 3);  // a UTF-8 BOM from spreadsheets
    if (line.find('\0') != std::string::npos) throw InputError(path, at(line_no) + "binary data (not a CSV manifest)");
    const std::string t = trim(line);
    if (t.empty() || t[0] == '#') continue;
    std::vector<std::string> f = split_csv(line, path, line_no);
    if (columns.empty()) {
      if (lower(f[0]) == "input") {
        std::set<std::string> seen;
        for (std::string& c : f) {
          c = lower(c);
          if (std::find(known_columns().begin(), known_columns().end(), c) == known_columns().end()) {
            std::string list;
            for (const auto& k : known_columns()) list += (list.empty() ? "" : ", ") + k;
            throw InputError(path, at(line_no) + "unknown column '" + c + "' (columns: " + list + ")");
          }
          if (!seen.insert(c).second) throw InputError(path, at(line_no) + "column '" + c + "' twice");
        }
        columns = f;
        continue;
      }
      columns = kPositionalColumns;
    }
    if (f.size() > columns.size()) {
      throw InputError(path, at(line_no) + std::to_string(f.size()) + " fields for " + std::to_string(columns.size()) + " columns");
    }
    std::map<std::string, std::string> v;
    for (std::size_t i = 0; i < f.size(); ++i) v[columns[i]] = f[i];
    BatchJob job;
    job.line = line_no;
    if (v["input"].empty()) throw InputError(path, at(line_no) + "no input");
    const fs::path input = fs::path(v["input"]).is_absolute() ? fs::path(v["input"]) : base / v["input"];
    job.input = input.lexically_normal().string();
    if (!fs::is_regular_file(job.input, ec)) throw InputError(path, at(line_no) + v["input"] + ": no such file");
    const std::string kind = lower(v["kind"]);
    if (kind.empty()) job.kind = kind_from_extension(job.input, path, line_no);
    else if (kind == "scan" || kind == "cloud") job.kind = BatchJobKind::Scan;
    else if (kind == "photo" || kind == "image") job.kind = BatchJobKind::Photo;
    else if (kind == "mask") job.kind = BatchJobKind::Mask;
    else throw InputError(path, at(line_no) + "kind '" + v["kind"] + "' is not scan, photo or mask");
    const bool image = job.kind != BatchJobKind::Scan;
    if (!v["species"].empty()) {
      if (!image) throw InputError(path, at(line_no) + "species applies to photos and masks; a scan's species is in its points");
      job.species = v["species"];
    }
    if (!v["season"].empty()) job.season = lower(v["season"]);
    if (!v["height"].empty()) {
      if (!image) throw InputError(path, at(line_no) + "height applies to photos and masks; a scan's height is measured");
      const std::string& h = v["height"];
      double value = 0;
      const auto r = std::from_chars(h.data(), h.data() + h.size(), value);
      if (r.ec != std::errc() || r.ptr != h.data() + h.size() || !std::isfinite(value) || value <= 0) {
        throw InputError(path, at(line_no) + "height '" + h + "' is not a positive number of metres");
      }
      job.height = value;
    }
    if (!v["seed"].empty()) {
      const std::string& s = v["seed"];
      std::uint64_t value = 0;
      const auto r = std::from_chars(s.data(), s.data() + s.size(), value);
      if (r.ec != std::errc() || r.ptr != s.data() + s.size()) {
        throw InputError(path, at(line_no) + "seed '" + s + "' is not a whole number");
      }
      job.seed = value;
    }
    std::istringstream opts(v["options"]);
    for (std::string o; opts >> o;) {
      if (batch_owned_flag(o)) throw InputError(path, at(line_no) + "option " + o + " is set by the batch itself (use the seed column for --seed)");
      job.options.push_back(o);
    }
    job.id = v["id"].empty() ? input.stem().string() : v["id"];
    if (!valid_id(job.id)) {
      throw InputError(path, at(line_no) + "id '" + job.id + "' must be letters, digits, '_', '-' or '.' (it names a folder)");
    }
    if (!ids.insert(job.id).second) {
      throw InputError(path, at(line_no) + "id '" + job.id + "' twice (two inputs with the same name: add an id column)");
    }
    m.jobs.push_back(std::move(job));
  }
  if (m.jobs.empty()) throw InputError(path, "no jobs (one input per line)");
  return m;
}

std::vector<BatchJob> batch_shard(const std::vector<BatchJob>& jobs, std::size_t index, std::size_t count) {
  if (count == 0 || index >= count) {
    throw InputError("--shard", std::to_string(index) + "/" + std::to_string(count) + ": the shard must be I/N with 0 <= I < N");
  }
  std::vector<BatchJob> out;
  for (std::size_t i = index; i < jobs.size(); i += count) out.push_back(jobs[i]);
  return out;
}

std::uint64_t fnv1a64(const void* data, std::size_t size, std::uint64_t seed) {
  constexpr std::uint64_t kPrime = 1099511628211ull;
  const auto* p = static_cast<const unsigned char*>(data);
  std::uint64_t h = seed;
  for (std::size_t i = 0; i < size; ++i) h = (h ^ p[i]) * kPrime;
  return h;
}

std::string batch_job_key(const std::string& version, const std::vector<std::string>& arguments, const std::string& input_path) {
  std::uint64_t h = fnv1a64(version.data(), version.size());
  for (const std::string& a : arguments) h = fnv1a64(a.c_str(), a.size() + 1, h);  // with its '\0': a|bc != ab|c
  std::ifstream in(input_path, std::ios::binary);
  if (!in) throw IoError(input_path, "cannot open");
  constexpr std::size_t kBlock = 1 << 20;
  std::vector<char> buf(kBlock);
  while (in) {
    in.read(buf.data(), static_cast<std::streamsize>(buf.size()));
    h = fnv1a64(buf.data(), static_cast<std::size_t>(in.gcount()), h);
  }
  if (in.bad()) throw IoError(input_path, "read failed");
  char hex[17];
  std::snprintf(hex, sizeof hex, "%016llx", static_cast<unsigned long long>(h));
  return hex;
}

void write_batch_job_status(const std::string& path, const BatchJobStatus& s) {
  nlohmann::json j = {{"id", s.id},           {"input", s.input},         {"kind", s.kind},
                      {"key", s.key},         {"version", s.version},     {"state", s.state},
                      {"exit_code", s.exit_code}, {"signal", s.signal},   {"seconds", s.seconds},
                      {"cpu_seconds", s.cpu_seconds}, {"peak_rss_mb", s.peak_rss_mb}, {"error", s.error},
                      {"outputs", s.outputs}};
  write_file_atomically(path, [&](std::ostream& out) { out << j.dump(2) << '\n'; });
}

std::optional<BatchJobStatus> read_batch_job_status(const std::string& path) {
  std::ifstream in(path);
  if (!in) return std::nullopt;
  const nlohmann::json j = nlohmann::json::parse(in, nullptr, /*allow_exceptions=*/false);
  if (!j.is_object() || !j.contains("state") || !j.contains("key")) return std::nullopt;
  BatchJobStatus s;
  try {
    s.id = j.value("id", "");
    s.input = j.value("input", "");
    s.kind = j.value("kind", "");
    s.key = j.value("key", "");
    s.version = j.value("version", "");
    s.state = j.value("state", "");
    s.exit_code = j.value("exit_code", 0);
    s.signal = j.value("signal", 0);
    s.seconds = j.value("seconds", 0.0);
    s.cpu_seconds = j.value("cpu_seconds", 0.0);
    s.peak_rss_mb = j.value("peak_rss_mb", 0.0);
    s.error = j.value("error", "");
    s.outputs = j.value("outputs", std::vector<std::string>{});
  } catch (const nlohmann::json::exception&) {
    return std::nullopt;  // hand-edited or from another tool: run the job again
  }
  return s;
}

namespace {

// The tree figures a user compares across a campaign, from NAME_tree.csv (docs/fit.md).
const std::vector<std::string> kTreeQuantities = {
    "tree_height_m",      "dbh_m", "total_volume_m3", "trunk_volume_m3", "branch_volume_m3", "number_of_branches",
    "crown_base_height_m", "crown_projection_area_convex_m2", "crown_projection_area_concave_m2",
    "crown_diameter_mean_m", "crown_volume_m3"};

std::map<std::string, std::string> read_tree_csv(const fs::path& path) {
  std::map<std::string, std::string> out;
  std::ifstream in(path);
  std::string line;
  while (std::getline(in, line)) {
    const std::size_t comma = line.find(',');
    if (comma == std::string::npos) continue;
    out[line.substr(0, comma)] = trim(line.substr(comma + 1));
  }
  return out;
}

std::string csv_field(const std::string& s) {
  if (s.find_first_of(",\"\n") == std::string::npos) return s;
  std::string q = "\"";
  for (char c : s) {
    if (c == '\n') c = ' ';
    q += c;
    if (c == '"') q += '"';
  }
  return q + "\"";
}

std::string number(double v, int digits) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", digits, v);
  return buf;
}

}  // namespace

BatchSummaryCounts write_batch_summary(const std::string& path, const std::string& root, const std::vector<BatchJob>& jobs) {
  BatchSummaryCounts counts;
  std::ostringstream csv;
  csv << "id,kind,input,state,exit_code,seconds,cpu_seconds,peak_rss_mb,mesh";
  for (const auto& q : kTreeQuantities) csv << ',' << q;
  csv << ",error\n";
  for (const BatchJob& job : jobs) {
    const fs::path dir = fs::path(root) / job.id;
    const std::optional<BatchJobStatus> s = read_batch_job_status((dir / "status.json").string());
    ++(!s ? counts.missing : s->state == "done" ? counts.done : counts.not_done);
    csv << csv_field(job.id) << ',' << batch_job_kind_name(job.kind) << ',' << csv_field(job.input) << ','
        << (s ? s->state : "missing") << ',';
    std::map<std::string, std::string> tree;
    if (s) {
      csv << s->exit_code << ',' << number(s->seconds, 3) << ',' << number(s->cpu_seconds, 3) << ',' << number(s->peak_rss_mb, 1)
          << ',';
      if (!s->outputs.empty()) csv << csv_field((fs::path(job.id) / s->outputs.front()).string());
      if (s->state == "done") {
        for (const std::string& o : s->outputs) {
          if (o.size() > 9 && o.compare(o.size() - 9, 9, "_tree.csv") == 0) tree = read_tree_csv(dir / o);
        }
      }
    } else {
      csv << ",,,,";
    }
    for (const auto& q : kTreeQuantities) {
      const auto it = tree.find(q);
      csv << ',' << (it == tree.end() || it->second == "NaN" || it->second == "nan" ? "" : csv_field(it->second));
    }
    csv << ',' << (s ? csv_field(s->error) : "") << '\n';
  }
  write_file_atomically(path, [&](std::ostream& out) { out << csv.str(); });
  return counts;
}

}  // namespace treerecon
