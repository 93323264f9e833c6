#pragma once
// Private helpers of the pipeline module.
#include <string>

#include "treerecon/core/error.h"
#include "treerecon/core/progress.h"

namespace treerecon::pipeline_detail {

// Cooperative cancellation between stages (Progress::cancel); begin()/update() check it inside.
inline void check_cancelled(const Progress& progress, const std::string& step) {
  if (progress.cancelled()) throw Cancelled(step, "cancelled");
}

}  // namespace treerecon::pipeline_detail
