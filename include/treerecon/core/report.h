#pragma once
// Per-stage timings and named metrics, written by `--report FILE.json`.
#include <chrono>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace treerecon {

class Report {
 public:
  // Times the scope it lives in as one stage.
  class Stage {
   public:
    Stage(Report& report, std::string name);
    ~Stage();
    Stage(const Stage&) = delete;
    Stage& operator=(const Stage&) = delete;

   private:
    Report& report_;
    std::string name_;
    std::chrono::steady_clock::time_point start_;
  };

  Stage stage(std::string name) { return Stage(*this, std::move(name)); }
  void add_seconds(const std::string& stage, double seconds);
  // Metrics: report.set("points_in", 1234); nested keys with '/' ("lod/0/triangles").
  void set(const std::string& key, nlohmann::json value);
  const nlohmann::json& metrics() const noexcept { return metrics_; }
  double seconds(const std::string& stage) const;
  double total_seconds() const;

  // {"command": ..., "stages": [{"name", "seconds"}], "total_seconds", "metrics": {...}}
  nlohmann::json to_json() const;
  void set_command(std::string command) { command_ = std::move(command); }
  // Written atomically; throws IoError.
  void write(const std::string& path) const;

 private:
  std::string command_;
  std::vector<std::pair<std::string, double>> stages_;
  nlohmann::json metrics_ = nlohmann::json::object();
};

}  // namespace treerecon
