#pragma once
// Looking at a volume: its front orthographic projection in the source image's pixel frame (to
// compare with the mask), and a CPU sphere tracer for previews from any direction.
#include <cstddef>

#include "treerecon/image/image.h"
#include "treerecon/sdf/volume.h"

namespace treerecon {

// Pixels (of a width x height image in the frame the volume was built in, see VolumeSource)
// whose ray along -Z hits the volume. The disturbance only thins the volume away from z = 0 and
// the primitives are centred on z = 0, so min over z of the SDF is reached at z = 0 and the
// projection is the z = 0 slice (tests check this against marching along z).
Mask front_projection(const Volume& volume, int width, int height);
Mask front_projection(const Volume& volume);  // at the source image size

struct RenderOptions {
  int width = 512, height = 512;
  double azimuth_deg = 0;    // 0: the photo's camera (on +Z looking along -Z); 90: from +X
  double elevation_deg = 10;
  double fov_deg = 30;
  int max_steps = 160;
  bool shade = true;         // false: hit mask only (benchmarks of the tracer)
};

struct RenderStats {
  std::size_t rays = 0, hits = 0, steps = 0;
  double seconds = 0;
};

// Over-relaxed sphere tracing (Keinert et al. 2014, "Enhanced Sphere Tracing") clipped to the
// bounding box, shaded with normals from the SDF gradient (tetrahedron differences) and
// ambient occlusion along the normal (Evans 2006 / Quilez). Multithreaded (TBB), deterministic.
RgbImage render_volume(const Volume& volume, const RenderOptions& options, RenderStats* stats = nullptr);

}  // namespace treerecon
