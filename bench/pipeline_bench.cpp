// End to end through the CLI: `treerecon image` on a 1024 x 1024 photo (issue #4 target: < 2 s
// on 2 cores) and on each shared photo at its own size. Wall time (UseRealTime) of the whole
// process: read, mask, volume, growth, meshing, leaves, write .glb.
#include <benchmark/benchmark.h>

#include <cstdlib>
#include <filesystem>
#include <string>

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

namespace {

const char* kPhotos[] = {"oak_field_0.jpg", "oak_sky_1.jpg", "tree_sunset_3.jpg", "tree_hill_5.jpg", "snow_tree.jpg"};

void run_image(benchmark::State& state, const std::string& in) {
  const auto out = (std::filesystem::temp_directory_path() / "treerecon_pipeline_bench.glb").string();
  const std::string cmd = std::string(TREERECON_CLI) + " --quiet image " + in + " -o " + out + " --lod";
  for (auto _ : state) {
    if (std::system(cmd.c_str()) != 0) {
      state.SkipWithError(("failed: " + cmd).c_str());
      return;
    }
  }
}

void BM_Image1024(benchmark::State& state) {
  const std::string src = std::string(TREERECON_SHARED_DATA) + "/photos/" + kPhotos[state.range(0)];
  if (!std::filesystem::exists(src)) {
    state.SkipWithError("shared photo absent");
    return;
  }
  cv::Mat img = cv::imread(src);
  cv::resize(img, img, cv::Size(1024, 1024), 0, 0, cv::INTER_CUBIC);
  const auto in = (std::filesystem::temp_directory_path() / "treerecon_pipeline_1024.png").string();
  cv::imwrite(in, img);
  state.SetLabel(kPhotos[state.range(0)]);
  run_image(state, in);
}
BENCHMARK(BM_Image1024)->DenseRange(0, 4)->UseRealTime()->Unit(benchmark::kMillisecond)->Iterations(3);

}  // namespace
