#include "treerecon/core/report.h"

#include "treerecon/core/file.h"

namespace treerecon {

Report::Stage::Stage(Report& report, std::string name)
    : report_(report), name_(std::move(name)), start_(std::chrono::steady_clock::now()) {}

Report::Stage::~Stage() {
  const std::chrono::duration<double> d = std::chrono::steady_clock::now() - start_;
  report_.add_seconds(name_, d.count());
}

void Report::add_seconds(const std::string& stage, double seconds) {
  for (auto& [name, s] : stages_) {
    if (name == stage) {
      s += seconds;
      return;
    }
  }
  stages_.emplace_back(stage, seconds);
}

void Report::set(const std::string& key, nlohmann::json value) {
  // Always objects, even for numeric parts ("lod/0"), unlike json_pointer.
  nlohmann::json* node = &metrics_;
  std::size_t start = 0;
  for (std::size_t slash = key.find('/'); slash != std::string::npos; slash = key.find('/', start)) {
    node = &(*node)[key.substr(start, slash - start)];
    start = slash + 1;
  }
  (*node)[key.substr(start)] = std::move(value);
}

double Report::seconds(const std::string& stage) const {
  for (const auto& [name, s] : stages_) {
    if (name == stage) return s;
  }
  return 0.0;
}

double Report::total_seconds() const {
  double t = 0;
  for (const auto& [name, s] : stages_) t += s;
  return t;
}

nlohmann::json Report::to_json() const {
  nlohmann::json j;
  j["command"] = command_;
  j["stages"] = nlohmann::json::array();
  for (const auto& [name, s] : stages_) j["stages"].push_back({{"name", name}, {"seconds", s}});
  j["total_seconds"] = total_seconds();
  j["metrics"] = metrics_;
  return j;
}

void Report::write(const std::string& path) const {
  const std::string text = to_json().dump(2) + "\n";
  write_file_atomically(path, [&](std::ostream& out) { out << text; });
}

}  // namespace treerecon
