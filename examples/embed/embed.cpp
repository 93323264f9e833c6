// The smallest program built on the installed library: a scan -> its skeleton, printed.
// usage: embed CLOUD   (PLY, XYZ, LAS or LAZ)
#include <cstdio>
#include <exception>

#include "treerecon/treerecon.h"

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: %s CLOUD\n", argv[0]);
    return 1;
  }
  try {
    const treerecon::PointCloud cloud = treerecon::read_point_cloud(argv[1]);
    treerecon::Progress progress(/*quiet=*/true);
    treerecon::Report report;
    const treerecon::Skeleton skeleton =
        treerecon::skeletonize(cloud, argv[1], treerecon::SkeletonOptions{}, progress, report);
    std::printf("points %zu\nnodes %zu\nbranches %zu\n", cloud.size(), skeleton.size(),
                skeleton.branches().size());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "error: %s: %s\n", argv[1], e.what());
    return 1;
  }
  return 0;
}
