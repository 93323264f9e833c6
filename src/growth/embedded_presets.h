#pragma once
// Species presets embedded at configure time (cmake/GrowthPresets.cmake).
#include <vector>

namespace treerecon::detail {

struct EmbeddedPreset {
  const char* name;  // file name without .json
  const char* json;
};

const std::vector<EmbeddedPreset>& embedded_presets();

}  // namespace treerecon::detail
