#pragma once
// The volume as a triangle mesh: surface nets (Gibson 1998; a dual contouring of the zero
// crossing, like OpenVDB's volumeToMesh) on a sparse narrow band of the sampled SDF, vertices
// projected onto the zero level by a Newton step along the gradient.
// Not OpenVDB: its Debian find module and headers need the Boost headers (libboost-iostreams-dev,
// ~150 MB) that nothing else here uses; this mesher is ~150 lines and needs nothing new.
#include "treerecon/core/mesh.h"
#include "treerecon/sdf/volume.h"

namespace treerecon {

// `resolution`: voxels along the volume's height. The mesh is Y-up, metres, closed, wound
// counter-clockwise seen from outside, one "bark" material, normals from the SDF gradient.
Mesh mesh_volume(const Volume& volume, int resolution = 160);

}  // namespace treerecon
