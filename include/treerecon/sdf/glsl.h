#pragma once
// The volume as a Shadertoy shader: paste into shadertoy.com (mainImage), drag to orbit.
#include <string>

#include "treerecon/sdf/volume.h"

namespace treerecon {

// GLSL ES 3.0 source with the primitives as constant arrays and the same SDF as
// Volume::distance (single precision), a sphere tracer, gradient normals and ambient occlusion.
std::string volume_to_glsl(const Volume& volume);

}  // namespace treerecon
