// The mask tool of `treerecon view` (/api/mask/*): known answers on a synthetic photo, bad input
// gets a 4xx with a message and the server keeps serving, saved masks read back and grow.
// Eigen (through the treerecon headers) before the socket headers (see server_test.cpp).
#include <chrono>
#include <cmath>
#include <fstream>
#include <thread>

#include <gtest/gtest.h>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "test_util.h"
#include "treerecon/core/error.h"
#include "treerecon/core/file.h"
#include "treerecon/image/image.h"
#include "treerecon/view/server.h"

#include <httplib.h>

namespace treerecon {
namespace {

namespace fs = std::filesystem;

std::string to_base64(const std::vector<std::uint8_t>& in) {
  static const char* k = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  for (std::size_t i = 0; i < in.size(); i += 3) {
    const std::uint32_t v = (std::uint32_t{in[i]} << 16) | (i + 1 < in.size() ? std::uint32_t{in[i + 1]} << 8 : 0) |
                            (i + 2 < in.size() ? std::uint32_t{in[i + 2]} : 0);
    out += k[(v >> 18) & 63];
    out += k[(v >> 12) & 63];
    out += i + 1 < in.size() ? k[(v >> 6) & 63] : '=';
    out += i + 2 < in.size() ? k[v & 63] : '=';
  }
  return out;
}

// A green crown (ellipse) and a brown trunk on a noisy sky above grass; `truth` is the tree.
RgbImage synthetic_photo(int w, int h, Mask& truth) {
  RgbImage img;
  img.width = w;
  img.height = h;
  img.pixels.resize(3 * static_cast<std::size_t>(w) * h);
  truth = Mask(w, h);
  std::uint32_t seed = 12345;
  auto noise = [&seed] {
    seed = seed * 1664525u + 1013904223u;
    return static_cast<int>((seed >> 24) % 13) - 6;
  };
  const double cx = 0.5 * w, cy = 0.375 * h, rx = 0.22 * w, ry = 0.23 * h;
  const int trunk_x0 = static_cast<int>(0.475 * w), trunk_x1 = static_cast<int>(0.525 * w);
  const int trunk_y1 = static_cast<int>(0.83 * h), ground = static_cast<int>(0.79 * h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const double ex = (x - cx) / rx, ey = (y - cy) / ry;
      const bool crown = ex * ex + ey * ey <= 1;
      const bool trunk = x >= trunk_x0 && x < trunk_x1 && y >= cy && y < trunk_y1;
      int c[3] = {150, 185, 230};
      if (y >= ground) c[0] = 110, c[1] = 150, c[2] = 70;
      if (crown) c[0] = 40, c[1] = 110, c[2] = 35;
      if (trunk) c[0] = 95, c[1] = 70, c[2] = 50;
      truth.set(x, y, crown || trunk);
      std::uint8_t* p = &img.pixels[3 * (static_cast<std::size_t>(y) * w + x)];
      for (int k = 0; k < 3; ++k) p[k] = static_cast<std::uint8_t>(std::clamp(c[k] + noise(), 0, 255));
    }
  return img;
}

class ViewMaskTool : public ::testing::Test {
 protected:
  void start(int w = 320, int h = 240) {
    dir_ = test::temp_dir();
    photo_ = synthetic_photo(w, h, truth_);
    write_png((dir_ / "tree_photo.png").string(), photo_);
    fs::copy_file(std::string(TREERECON_SOURCE_DIR) + "/examples/tree_mask.png", dir_ / "tree_mask.png");
    fs::copy_file(std::string(TREERECON_SOURCE_DIR) + "/examples/skeleton_y.json", dir_ / "skeleton_y.json");
    ViewServerOptions o;
    o.output_dir = (dir_ / "out").string();
    o.quiet = true;
    // Stands in for the growth code: records the mask it was given and writes a placeholder.
    o.grow_function = [this](const Volume&, const std::optional<Mask>& mask, const std::string&, const ViewGrowRequest&,
                    const std::string& output, Progress&, Report&) {
      grown_mask_ = mask ? mask->count() : 0;
      write_file_atomically(output, [](std::ostream& s) { s << "glTF"; });
    };
    // The mask first: the photo must still be chosen for the mask tool.
    server_ = std::make_unique<ViewServer>(std::vector<std::string>{(dir_ / "tree_mask.png").string(),
                                                                    (dir_ / "tree_photo.png").string(),
                                                                    (dir_ / "skeleton_y.json").string()},
                                           o);
    port_ = server_->bind();
    thread_ = std::thread([this] { server_->run(); });
    client_ = std::make_unique<httplib::Client>("127.0.0.1", port_);
    client_->set_connection_timeout(5);
    client_->set_read_timeout(30);
  }
  void TearDown() override {
    if (server_) server_->stop();
    if (thread_.joinable()) thread_.join();
  }
  struct Answer {
    int status = -1;
    nlohmann::json body;
  };
  Answer post(const std::string& path, const nlohmann::json& body) {
    return post_raw(path, body.dump());
  }
  Answer post_raw(const std::string& path, const std::string& body) {
    auto r = client_->Post(path.c_str(), body, "application/json");
    Answer a;
    if (!r) return a;
    a.status = r->status;
    a.body = nlohmann::json::parse(r->body, nullptr, false);
    return a;
  }
  // Saves `mask` (base64 PNG from an answer) and reads the file back.
  Mask save_and_read(const std::string& mask_b64, const std::string& output) {
    const Answer s = post("/api/mask/save", {{"photo", "tree_photo.png"}, {"mask", mask_b64}, {"output", output}});
    EXPECT_EQ(s.status, 200) << s.body.dump();
    const LoadedImage li = load_image((dir_ / "out" / output).string());
    EXPECT_TRUE(li.looks_like_mask);
    Mask m(li.rgb.width, li.rgb.height);
    for (std::size_t i = 0; i < m.pixels.size(); ++i) m.pixels[i] = li.rgb.pixels[3 * i] > 127 ? 255 : 0;
    return m;
  }
  bool serving() {
    auto r = client_->Get("/api/files");
    return r && r->status == 200;
  }

  fs::path dir_;
  RgbImage photo_;
  Mask truth_;
  std::size_t grown_mask_ = 0;
  std::unique_ptr<ViewServer> server_;
  std::thread thread_;
  int port_ = 0;
  std::unique_ptr<httplib::Client> client_;
};

TEST_F(ViewMaskTool, OpensWithTheFirstPhotoNotAMask) {
  start();
  EXPECT_EQ(server_->mask_photo(), "tree_photo.png");
  auto r = client_->Get("/api/files");
  ASSERT_TRUE(r);
  EXPECT_EQ(nlohmann::json::parse(r->body)["mask_photo"], "tree_photo.png");
}

TEST_F(ViewMaskTool, OpenGivesTheDecodedSizeAndTheExifOrientation) {
  start();
  const Answer a = post("/api/mask/open", {{"photo", "tree_photo.png"}});
  ASSERT_EQ(a.status, 200) << a.body.dump();
  EXPECT_EQ(a.body["width"], 320);
  EXPECT_EQ(a.body["height"], 240);
  EXPECT_EQ(a.body["orientation"], 1);
  // A JPEG with an EXIF APP1 segment saying "turn a quarter clockwise" (orientation 6), in both
  // byte orders.
  const cv::Mat rgb(photo_.height, photo_.width, CV_8UC3, photo_.pixels.data());
  std::vector<std::uint8_t> jpeg;
  ASSERT_TRUE(cv::imencode(".jpg", rgb, jpeg));
  for (const bool little : {true, false}) {
    std::vector<std::uint8_t> tiff = little ? std::vector<std::uint8_t>{'I', 'I', 42, 0, 8, 0, 0, 0, 1, 0, 0x12, 0x01, 3, 0, 1, 0, 0, 0, 6, 0, 0, 0, 0, 0, 0, 0}
                                            : std::vector<std::uint8_t>{'M', 'M', 0, 42, 0, 0, 0, 8, 0, 1, 0x01, 0x12, 0, 3, 0, 0, 0, 1, 0, 6, 0, 0, 0, 0, 0, 0};
    std::vector<std::uint8_t> app1 = {0xff, 0xe1, 0, 0, 'E', 'x', 'i', 'f', 0, 0};
    app1.insert(app1.end(), tiff.begin(), tiff.end());
    app1[2] = static_cast<std::uint8_t>((app1.size() - 2) >> 8);
    app1[3] = static_cast<std::uint8_t>((app1.size() - 2) & 0xff);
    std::vector<std::uint8_t> turned(jpeg.begin(), jpeg.begin() + 2);
    turned.insert(turned.end(), app1.begin(), app1.end());
    turned.insert(turned.end(), jpeg.begin() + 2, jpeg.end());
    const std::string name = little ? "turned_ii.jpg" : "turned_mm.jpg";
    auto up = client_->Post(("/api/upload?name=" + name).c_str(), std::string(turned.begin(), turned.end()), "image/jpeg");
    ASSERT_TRUE(up);
    ASSERT_EQ(up->status, 200) << up->body;
    const Answer t = post("/api/mask/open", {{"photo", name}});
    ASSERT_EQ(t.status, 200) << t.body.dump();
    EXPECT_EQ(t.body["width"], 240);  // turned upright by the decoder, as the browser shows it
    EXPECT_EQ(t.body["height"], 320);
    EXPECT_EQ(t.body["orientation"], 1) << name;  // nothing left for the page to undo
    EXPECT_EQ(t.body["exif_orientation"], 6) << name;
  }
  // A corrupt JPEG: 422, and the server keeps serving.
  std::string broken(reinterpret_cast<const char*>(jpeg.data()), 600);
  ASSERT_EQ(client_->Post("/api/upload?name=broken.jpg", broken, "image/jpeg")->status, 200);
  EXPECT_EQ(post("/api/mask/open", {{"photo", "broken.jpg"}}).status, 422);
  EXPECT_TRUE(serving());
}

TEST_F(ViewMaskTool, BoxFindsTheDrawnTreeAndTheSavedMaskReadsBack) {
  start();
  const Answer a = post("/api/mask/box", {{"photo", "tree_photo.png"}, {"box", {80, 25, 240, 205}}});
  ASSERT_EQ(a.status, 200) << a.body.dump();
  EXPECT_EQ(a.body["width"], 320);
  EXPECT_EQ(a.body["height"], 240);
  EXPECT_GT(a.body["pixels"].get<double>(), 0.8 * static_cast<double>(truth_.count()));
  const Mask m = save_and_read(a.body["mask"], "tree_photo_mask.png");
  ASSERT_EQ(m.width, 320);
  EXPECT_EQ(m.count(), a.body["pixels"].get<std::size_t>());
  EXPECT_GT(mask_iou(m, truth_), 0.9);
  // The saved mask is listed (written) and can be grown from with the existing grow task.
  auto files = nlohmann::json::parse(client_->Get("/api/files")->body)["files"];
  EXPECT_TRUE(std::any_of(files.begin(), files.end(), [](const nlohmann::json& f) {
    return f["name"] == "tree_photo_mask.png" && f["kind"] == "image" && f["written"] == true;
  }));
  const Answer run = post("/api/run", {{"task", "grow"}, {"input", "tree_photo_mask.png"}, {"output", "tree.glb"}, {"mask", true}});
  ASSERT_EQ(run.status, 200) << run.body.dump();
  nlohmann::json job;
  for (int i = 0; i < 400; ++i) {
    job = nlohmann::json::parse(client_->Get(("/api/job?id=" + std::to_string(run.body["job"].get<int>())).c_str())->body);
    if (job["state"] != "running") break;
    std::this_thread::sleep_for(std::chrono::milliseconds(25));
  }
  ASSERT_EQ(job["state"], "done") << job.dump();
  EXPECT_TRUE(fs::exists(dir_ / "out" / "tree.glb"));
  // The grown silhouette is the saved mask (drawn masks are cleaned pixel-exact).
  EXPECT_NEAR(static_cast<double>(grown_mask_), static_cast<double>(m.count()), 0.02 * static_cast<double>(m.count()));
}

TEST_F(ViewMaskTool, RefineWithStrokesAndPaint) {
  start();
  // A start that misses the trunk and spills into the sky on the left.
  Mask start_mask(320, 240);
  for (int y = 30; y < 150; ++y)
    for (int x = 40; x < 232; ++x) start_mask.set(x, y, true);
  const std::string b64 = to_base64(encode_png(start_mask));
  const nlohmann::json strokes = {
      {{"mode", "add"}, {"radius", 2}, {"points", {{160, 150}, {160, 195}}}},    // down the trunk
      {{"mode", "remove"}, {"radius", 2}, {"points", {{50, 40}, {50, 140}}}}};  // through the sky
  const Answer r = post("/api/mask/refine", {{"photo", "tree_photo.png"}, {"mask", b64}, {"strokes", strokes}});
  ASSERT_EQ(r.status, 200) << r.body.dump();
  const Mask refined = save_and_read(r.body["mask"], "refined_mask.png");
  EXPECT_GT(mask_iou(refined, truth_), 0.85);
  EXPECT_TRUE(refined.at(160, 180));
  EXPECT_FALSE(refined.at(50, 90));

  // Paint: strokes applied as drawn, later strokes over earlier ones, no GrabCut.
  const nlohmann::json paint = {
      {{"mode", "add"}, {"radius", 5}, {"points", {{100, 100}, {200, 100}}}},
      {{"mode", "remove"}, {"radius", 5}, {"points", {{150, 100}}}}};
  const Answer p = post("/api/mask/refine", {{"photo", "tree_photo.png"}, {"strokes", paint}, {"method", "paint"}});
  ASSERT_EQ(p.status, 200) << p.body.dump();
  const Mask painted = save_and_read(p.body["mask"], "painted_mask.png");
  // A 100 x 10 band with round caps, less a disc of radius 5 (pi r^2 each).
  const double expected = 100 * 10 + M_PI * 25 - M_PI * 25;
  EXPECT_NEAR(static_cast<double>(painted.count()), expected, 0.08 * expected);
  EXPECT_TRUE(painted.at(120, 100));
  EXPECT_FALSE(painted.at(150, 100));
  EXPECT_FALSE(painted.at(120, 110));
}

TEST_F(ViewMaskTool, AutoMaskOfTheSyntheticPhoto) {
  start();
  const Answer a = post("/api/mask/auto", {{"photo", "tree_photo.png"}});
  ASSERT_EQ(a.status, 200) << a.body.dump();
  EXPECT_EQ(a.body["mode"], "photo");
  EXPECT_TRUE(a.body["warnings"].is_array());
  const Mask m = save_and_read(a.body["mask"], "auto_mask.png");
  EXPECT_GT(mask_iou(m, truth_), 0.8);
}

TEST_F(ViewMaskTool, BadRequestsGet4xxWithAMessageAndTheServerKeepsServing) {
  start();
  const auto expect = [&](const Answer& a, int status, const std::string& part) {
    EXPECT_EQ(a.status, status) << a.body.dump();
    ASSERT_TRUE(a.body.is_object() && a.body.contains("error")) << a.body.dump();
    EXPECT_NE(a.body["error"].get<std::string>().find(part), std::string::npos) << a.body["error"];
  };
  const std::string photo = "tree_photo.png";
  // Boxes: outside the photo, too small, malformed.
  expect(post("/api/mask/box", {{"photo", photo}, {"box", {400, 10, 500, 50}}}), 422, "box");
  expect(post("/api/mask/box", {{"photo", photo}, {"box", {10, 10, 14, 200}}}), 422, "box");
  expect(post("/api/mask/box", {{"photo", photo}, {"box", {1, 2, 3}}}), 400, "box");
  expect(post("/api/mask/box", {{"photo", photo}, {"box", {0, 0, 1e300, 5}}}), 400, "box");
  expect(post("/api/mask/box", {{"photo", photo}}), 400, "box");
  expect(post("/api/mask/box", {{"photo", photo}, {"box", {80, 25, 240, 205}}, {"work_size", 10}}), 400, "work_size");
  expect(post("/api/mask/box", {{"photo", photo}, {"box", {80, 25, 240, 205}}, {"iterations", 0}}), 400, "iterations");
  // Photos: unknown, not an image, a path.
  expect(post("/api/mask/box", {{"photo", "nope.png"}, {"box", {0, 0, 100, 100}}}), 404, "nope.png");
  expect(post("/api/mask/box", {{"photo", "skeleton_y.json"}, {"box", {0, 0, 100, 100}}}), 400, "skeleton");
  expect(post("/api/mask/auto", {{"photo", "../tree_photo.png"}}), 400, "file name");
  expect(post_raw("/api/mask/refine", "{not json"), 400, "JSON");
  expect(post_raw("/api/mask/refine", "[1, 2]"), 400, "object");
  // Masks: not base64, not a PNG, the wrong size, corrupt, an absurd size in the header.
  expect(post("/api/mask/refine", {{"photo", photo}, {"mask", "%%%"}}), 400, "base64");
  expect(post("/api/mask/refine", {{"photo", photo}, {"mask", to_base64({1, 2, 3, 4, 5})}}), 422, "not a PNG");
  expect(post("/api/mask/refine", {{"photo", photo}, {"mask", to_base64(encode_png(Mask(32, 24)))}}), 422, "32 x 24");
  std::vector<std::uint8_t> corrupt = encode_png(Mask(320, 240));
  for (std::size_t i = 40; i < corrupt.size(); ++i) corrupt[i] = static_cast<std::uint8_t>(i * 7);
  expect(post("/api/mask/refine", {{"photo", photo}, {"mask", to_base64(corrupt)}}), 422, "");
  std::vector<std::uint8_t> bomb = encode_png(Mask(320, 240));
  bomb[16] = 0x7f;  // width ~2^31 in IHDR
  expect(post("/api/mask/save", {{"photo", photo}, {"mask", to_base64(bomb)}}), 422, "the photo 320 x 240");
  // Strokes: bad mode, radius, points; too many points.
  const auto strokes = [&](const std::string& mode, double radius, nlohmann::json points) {
    return post("/api/mask/refine",
                {{"photo", photo}, {"strokes", {{{"mode", mode}, {"radius", radius}, {"points", std::move(points)}}}}});
  };
  expect(strokes("x", 3, {{1, 1}}), 400, "mode");
  expect(strokes("add", 0, {{1, 1}}), 400, "radius");
  expect(strokes("add", 3, {{1}}), 400, "[x, y]");
  expect(strokes("add", 3, nlohmann::json::array()), 400, "points");
  nlohmann::json many = nlohmann::json::array();
  for (int i = 0; i < 60000; ++i) many.push_back({i % 300, 5});
  expect(strokes("add", 3, many), 413, "stroke points");
  expect(post("/api/mask/refine", {{"photo", photo}, {"method", "magic"}}), 400, "method");
  // Saves: empty mask, no mask, over the photo, outside the output folder, a foreign file.
  expect(post("/api/mask/save", {{"photo", photo}, {"mask", to_base64(encode_png(Mask(320, 240)))}}), 422, "empty");
  expect(post("/api/mask/save", {{"photo", photo}}), 400, "mask");
  Mask some(320, 240);
  some.set(5, 5, true);
  const auto save_as = [&](const std::string& output) {
    return post("/api/mask/save", {{"photo", photo}, {"mask", to_base64(encode_png(some))}, {"output", output}});
  };
  expect(save_as("../x.png"), 400, "output name");
  expect(save_as("x.jpg"), 400, ".png");
  expect(save_as("tree_photo.png"), 400, "over the photo");
  std::ofstream(dir_ / "out" / "foreign_mask.png") << "not ours";
  expect(save_as("foreign_mask.png"), 409, "already exists");
  EXPECT_TRUE(serving());
  // A good request still works after all that.
  EXPECT_EQ(post("/api/mask/box", {{"photo", photo}, {"box", {80, 25, 240, 205}}}).status, 200);
}

}  // namespace
}  // namespace treerecon
