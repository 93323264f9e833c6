// treerecon info FILE [--json]: what a cloud, mesh or skeleton file holds.
#include <cstdio>
#include <iostream>

#include "command.h"
#include "treerecon/io/file_info.h"

namespace treerecon::cli {
namespace {

std::string fmt_value(const nlohmann::json& v) {
  if (v.is_number_float()) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.4f", v.get<double>());
    return buf;
  }
  if (v.is_string()) return v.get<std::string>();
  if (v.is_array()) {
    std::string s;
    for (const auto& e : v) s += (s.empty() ? "" : " ") + fmt_value(e);
    return s;
  }
  return v.dump();
}

// Plain "key: value" lines, nested objects indented.
void print_text(const nlohmann::json& j, const std::string& indent) {
  for (const auto& [key, v] : j.items()) {
    if (v.is_object()) {
      std::cout << indent << key << ":\n";
      print_text(v, indent + "  ");
    } else if (v.is_array() && !v.empty() && v.front().is_object()) {
      for (std::size_t i = 0; i < v.size(); ++i) {
        std::cout << indent << key << "[" << i << "]:\n";
        print_text(v[i], indent + "  ");
      }
    } else {
      std::cout << indent << key << ": " << fmt_value(v) << "\n";
    }
  }
}

const bool registered = register_command(
    "info", "Show what a point cloud, mesh or skeleton file holds", [](CLI::App& sub) {
      auto path = std::make_shared<std::string>();
      auto json = std::make_shared<bool>(false);
      sub.add_option("file", *path, "Point cloud, mesh or skeleton")->required();
      sub.add_flag("--json", *json, "Print JSON instead of text");
      return [path, json](Context& ctx) {
        nlohmann::json j;
        {
          auto stage = ctx.report.stage("read");
          j = describe_file(*path);
        }
        ctx.report.set("info", j);
        if (*json) {
          std::cout << j.dump(2) << "\n";
        } else {
          print_text(j, "");
        }
      };
    });

}  // namespace
}  // namespace treerecon::cli
