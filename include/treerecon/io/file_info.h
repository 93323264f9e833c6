#pragma once
// What a file holds, for `treerecon info`: kind (point cloud, mesh, skeleton), counts,
// bounds and properties.
#include <string>

#include <nlohmann/json.hpp>

namespace treerecon {

nlohmann::json describe_file(const std::string& path);

}  // namespace treerecon
