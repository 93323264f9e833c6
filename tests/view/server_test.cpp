// The `treerecon view` server: request names never leave the registered files, bodies are
// limited, malformed requests get a 4xx and the server keeps serving.
// Eigen (through the treerecon headers) before the socket headers: <resolv.h> defines a macro
// `_res` that clashes with Eigen parameter names.
#include "treerecon/view/server.h"

#include <cstring>
#include <fstream>
#include <thread>

#include <gtest/gtest.h>

#include "test_util.h"
#include "treerecon/core/error.h"
#include "treerecon/io/point_cloud_io.h"
#include "treerecon/io/skeleton_io.h"
#include "treerecon/skeleton/edit.h"
#include "view/assets.h"

#include <arpa/inet.h>
#include <httplib.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

namespace treerecon {
namespace {

namespace fs = std::filesystem;

std::string example(const std::string& name) { return std::string(TREERECON_SOURCE_DIR) + "/examples/" + name; }

// A server on a free port in a thread, with the small examples registered.
class ViewServerTest : public ::testing::Test {
 protected:
  void start(ViewServerOptions o = {}) {
    dir_ = test::temp_dir();
    o.output_dir = (dir_ / "out").string();
    o.quiet = true;
    // A secret beside the registered files: it must never be served.
    std::ofstream(dir_ / "secret.txt") << "do not serve";
    fs::copy_file(example("skeleton_y.json"), dir_ / "skeleton_y.json");
    fs::copy_file(example("tree_mask.png"), dir_ / "tree_mask.png");
    server_ = std::make_unique<ViewServer>(
        std::vector<std::string>{(dir_ / "skeleton_y.json").string(), (dir_ / "tree_mask.png").string()}, o);
    port_ = server_->bind();
    thread_ = std::thread([this] { server_->run(); });
    client_ = std::make_unique<httplib::Client>("127.0.0.1", port_);
    client_->set_connection_timeout(5);
    client_->set_read_timeout(10);
  }
  void TearDown() override {
    if (server_) server_->stop();
    if (thread_.joinable()) thread_.join();
  }
  int get_status(const std::string& path) {
    auto r = client_->Get(path.c_str());
    return r ? r->status : -1;
  }
  // Sends raw bytes on a fresh connection and returns the whole answer.
  // half_close: end the request stream after the bytes (for malformed requests the server
  // should answer from what it got instead of waiting for more).
  std::string raw(const std::string& bytes, bool half_close = false) {
    const int s = ::socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(static_cast<std::uint16_t>(port_));
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (::connect(s, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
      ::close(s);
      return "connect failed";
    }
    timeval tv{5, 0};
    ::setsockopt(s, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
    (void)::send(s, bytes.data(), bytes.size(), MSG_NOSIGNAL);
    if (half_close) ::shutdown(s, SHUT_WR);
    std::string out;
    char buf[4096];
    for (ssize_t n; (n = ::recv(s, buf, sizeof buf, 0)) > 0;) out.append(buf, static_cast<std::size_t>(n));
    ::close(s);
    return out;
  }

  fs::path dir_;
  std::unique_ptr<ViewServer> server_;
  std::thread thread_;
  int port_ = 0;
  std::unique_ptr<httplib::Client> client_;
};

TEST(ViewNames, PlainFileNamesOnly) {
  EXPECT_EQ(request_name_problem("tree.json"), "");
  EXPECT_EQ(request_name_problem("tree~2.json"), "");
  EXPECT_EQ(request_name_problem(".."), "is '..'");
  EXPECT_EQ(request_name_problem("."), "is '.'");
  EXPECT_EQ(request_name_problem("../etc/passwd"), "contains '/' (request names are plain file names)");
  EXPECT_EQ(request_name_problem("/etc/passwd"), "contains '/' (request names are plain file names)");
  EXPECT_EQ(request_name_problem("..\\boot.ini"), "contains '\\' (request names are plain file names)");
  EXPECT_EQ(request_name_problem("a..b"), "contains '..'");
  EXPECT_EQ(request_name_problem(std::string("a\0b", 3)), "contains a NUL byte");
  EXPECT_EQ(request_name_problem("a\nb"), "contains a control character");
  EXPECT_EQ(request_name_problem(""), "is empty");
  EXPECT_EQ(request_name_problem(std::string(256, 'a')), "is longer than 255 bytes");
}

TEST(ViewFiles, KindsByExtensionAndContent) {
  EXPECT_EQ(view_file_kind(example("scan_small.xyz")), ViewFileKind::Cloud);
  EXPECT_EQ(view_file_kind(example("skeleton_y.json")), ViewFileKind::Skeleton);
  EXPECT_EQ(view_file_kind(example("tree_mask.png")), ViewFileKind::Image);
  EXPECT_EQ(view_file_kind(test::fixture("xyz/comma_header.csv")), ViewFileKind::Cloud);
  const auto dir = test::temp_dir();
  std::ofstream(dir / "edits.json") << R"({"edits": []})";
  EXPECT_EQ(view_file_kind((dir / "edits.json").string()), ViewFileKind::EditScript);
  std::ofstream(dir / "qsm.csv") << "radius,length,start_x\n0.1,0.5,0\n";
  EXPECT_EQ(view_file_kind((dir / "qsm.csv").string()), ViewFileKind::Table);
  std::ofstream(dir / "other.json") << R"({"hello": 1})";
  EXPECT_THROW(view_file_kind((dir / "other.json").string()), InputError);
  std::ofstream(dir / "notes.docx") << "x";
  try {
    view_file_kind((dir / "notes.docx").string());
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("does not open '.docx'"), std::string::npos) << e.what();
  }
}

TEST(ViewCloud, EncodingIsASeededPermutationWithTheHeader) {
  PointCloud c = read_point_cloud(example("scan_small.xyz"));
  c.set_origin(Eigen::Vector3d(500000.0, 5000000.0, 100.0));
  std::vector<std::uint32_t> order;
  const auto bytes = encode_view_cloud(c, 1, &order);
  ASSERT_EQ(bytes.size(), 64 + 12 * c.size());
  EXPECT_EQ(std::string(bytes.begin(), bytes.begin() + 4), "TRVC");
  std::uint32_t n = 0, flags = 7;
  double origin[3];
  std::memcpy(&n, bytes.data() + 8, 4);
  std::memcpy(&flags, bytes.data() + 12, 4);
  std::memcpy(origin, bytes.data() + 16, 24);
  EXPECT_EQ(n, c.size());
  EXPECT_EQ(flags, 0u);  // no colours, Z-up
  EXPECT_EQ(origin[0], 500000.0);
  EXPECT_EQ(origin[1], 5000000.0);
  // Every input point once, positions as given, in an order that is not the input order.
  std::vector<bool> seen(c.size(), false);
  std::size_t moved = 0;
  for (std::size_t i = 0; i < order.size(); ++i) {
    ASSERT_LT(order[i], c.size());
    ASSERT_FALSE(seen[order[i]]);
    seen[order[i]] = true;
    moved += order[i] != i;
    float p[3];
    std::memcpy(p, bytes.data() + 64 + 12 * i, 12);
    ASSERT_EQ(p[0], c.positions()[order[i]].x());
    ASSERT_EQ(p[2], c.positions()[order[i]].z());
  }
  EXPECT_GT(moved, c.size() / 2);
  EXPECT_EQ(encode_view_cloud(c, 1), bytes);  // same seed, same bytes
}

TEST_F(ViewServerTest, ListsAndServesOnlyTheGivenFiles) {
  start();
  auto r = client_->Get("/api/files");
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 200);
  const auto j = nlohmann::json::parse(r->body);
  ASSERT_EQ(j["files"].size(), 2u);
  EXPECT_EQ(j["files"][0]["name"], "skeleton_y.json");
  EXPECT_EQ(j["files"][0]["kind"], "skeleton");
  EXPECT_EQ(j["files"][1]["kind"], "image");
  auto png = client_->Get("/api/raw?name=tree_mask.png");
  ASSERT_TRUE(png);
  EXPECT_EQ(png->status, 200);
  EXPECT_EQ(png->get_header_value("Content-Type"), "image/png");
  EXPECT_EQ(png->body.size(), fs::file_size(dir_ / "tree_mask.png"));
  // The file beside them is not reachable, by name or by any path.
  EXPECT_EQ(get_status("/api/raw?name=secret.txt"), 404);
  EXPECT_EQ(get_status("/api/raw?name=..%2Fsecret.txt"), 400);
  EXPECT_EQ(get_status("/api/raw?name=../secret.txt"), 400);
  EXPECT_EQ(get_status("/secret.txt"), 404);
  EXPECT_EQ(get_status("/three/../secret.txt"), 404);
  EXPECT_EQ(get_status("/api/raw"), 400);
  EXPECT_EQ(get_status("/api/nothing"), 404);
}

TEST_F(ViewServerTest, RefusesPathTraversalAndAbsolutePaths) {
  start();
  for (const char* name : {"..", "../../../../etc/passwd", "%2e%2e%2f%2e%2e%2fetc%2fpasswd", "/etc/passwd",
                                  "%2Fetc%2Fpasswd", "..%5C..%5Cwindows", "skeleton_y.json%00.png", "a%0Ab"}) {
    for (const char* route : {"/api/raw?name=", "/api/skeleton?name=", "/api/cloud?name=", "/api/volume?name="}) {
      auto r = client_->Get((std::string(route) + name).c_str());
      ASSERT_TRUE(r) << route << name;
      EXPECT_EQ(r->status, 400) << route << name << ": " << r->body;
      EXPECT_NE(r->body.find("\"error\""), std::string::npos);
    }
  }
  // Raw request lines with traversal in the path itself.
  for (const char* target : {"/../../../etc/passwd", "/%2e%2e/%2e%2e/etc/passwd", "//etc/passwd", "/three/../../../etc/passwd"}) {
    const std::string answer = raw(std::string("GET ") + target + " HTTP/1.1\r\nHost: 127.0.0.1:" + std::to_string(port_) + "\r\nConnection: close\r\n\r\n");
    ASSERT_GE(answer.size(), 12u) << target;
    EXPECT_EQ(answer[9], '4') << target << ": " << answer.substr(0, 40);
    EXPECT_EQ(answer.find("root:"), std::string::npos);
  }
  // Outputs cannot leave the output folder either.
  for (const char* out : {"../escape.json", "/tmp/escape.json", ".hidden.json", "sub/dir.json"}) {
    const nlohmann::json body = {{"skeleton", "skeleton_y.json"}, {"edits", {{"edits", nlohmann::json::array()}}}, {"output", out}};
    auto r = client_->Post("/api/save", body.dump(), "application/json");
    ASSERT_TRUE(r);
    EXPECT_EQ(r->status, 400) << out << ": " << r->body;
  }
  EXPECT_FALSE(fs::exists(dir_ / "escape.json"));
  EXPECT_FALSE(fs::exists("/tmp/escape.json"));
}

TEST_F(ViewServerTest, OversizedUploadsGet413AndTheServerKeepsServing) {
  ViewServerOptions o;
  o.max_upload_bytes = 4096;
  start(o);
  const std::string big(100000, 'x');
  auto r = client_->Post("/api/upload?name=big.xyz", big, "application/octet-stream");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 413);
  EXPECT_FALSE(fs::exists(dir_ / "out" / "big.xyz"));
  // A small valid upload is written into the output folder and registered.
  auto ok = client_->Post("/api/upload?name=small.xyz", std::string("0 0 0\n1 0 0\n0 1 0\n0 0 1\n"), "application/octet-stream");
  ASSERT_TRUE(ok);
  EXPECT_EQ(ok->status, 200) << ok->body;
  EXPECT_TRUE(fs::exists(dir_ / "out" / "small.xyz"));
  auto cloud = client_->Get("/api/cloud?name=small.xyz");
  ASSERT_TRUE(cloud);
  EXPECT_EQ(cloud->status, 200);
  EXPECT_EQ(cloud->body.size(), 64u + 4 * 12);
  // Uploads cannot name other folders, nor overwrite files the server did not write.
  auto bad = client_->Post("/api/upload?name=..%2Fsmall.xyz", std::string("0 0 0\n"), "application/octet-stream");
  ASSERT_TRUE(bad);
  EXPECT_EQ(bad->status, 400);
  std::ofstream(dir_ / "out" / "mine.xyz") << "0 0 0\n";
  auto clash = client_->Post("/api/upload?name=mine.xyz", std::string("1 1 1\n"), "application/octet-stream");
  ASSERT_TRUE(clash);
  EXPECT_EQ(clash->status, 409);
  // An upload the viewer cannot read is refused and removed.
  auto junk = client_->Post("/api/upload?name=junk.json", std::string("{\"hello\": 1}"), "application/json");
  ASSERT_TRUE(junk);
  EXPECT_EQ(junk->status, 422);
  EXPECT_FALSE(fs::exists(dir_ / "out" / "junk.json"));
  EXPECT_EQ(get_status("/api/files"), 200);
}

TEST_F(ViewServerTest, MalformedRequestsGet4xxNeverACrash) {
  start();
  const std::string host = "Host: 127.0.0.1:" + std::to_string(port_) + "\r\n";
  for (const std::string& bytes :
       {std::string("\x01\x02\x03garbage\r\n\r\n"), std::string("GET\r\n\r\n"), std::string("GET / HTTP/9.9\r\n\r\n"),
        "POST /api/edit HTTP/1.1\r\n" + host + "Content-Length: 99999999999999999999\r\n\r\n{",
        "POST /api/edit HTTP/1.1\r\n" + host + "Content-Length: -5\r\n\r\n",
        "GET /" + std::string(20000, 'a') + " HTTP/1.1\r\n" + host + "\r\n",
        "GET / HTTP/1.1\r\n" + host + "X: " + std::string(20000, 'b') + "\r\n\r\n"}) {
    const std::string answer = raw(bytes, true);
    if (!answer.empty()) {
      ASSERT_GE(answer.size(), 12u) << bytes.substr(0, 40);
      EXPECT_EQ(answer[9], '4') << bytes.substr(0, 40) << " -> " << answer.substr(0, 60);
    }
  }
  auto post = [&](const std::string& path, const std::string& body) {
    auto r = client_->Post(path.c_str(), body, "application/json");
    return r ? r->status : -1;
  };
  EXPECT_EQ(post("/api/edit", "{not json"), 400);
  EXPECT_EQ(post("/api/edit", "[1, 2]"), 400);
  EXPECT_EQ(post("/api/edit", R"({"skeleton": 5})"), 400);
  EXPECT_EQ(post("/api/edit", R"({"skeleton": "nope.json", "edits": {"edits": []}})"), 404);
  EXPECT_EQ(post("/api/edit", R"({"skeleton": "tree_mask.png", "edits": {"edits": []}})"), 400);
  EXPECT_EQ(post("/api/edit", R"({"skeleton": "skeleton_y.json", "edits": {"edits": [{"op": "twist"}]}})"), 422);
  EXPECT_EQ(post("/api/edit", R"({"skeleton": "skeleton_y.json", "edits": {"edits": [{"op": "drag", "node": 999, "to": [0, 0, 0]}]}})"), 422);
  EXPECT_EQ(post("/api/run", R"({"task": "fly", "input": "skeleton_y.json", "output": "x.json"})"), 400);
  EXPECT_EQ(post("/api/run", R"({"task": "skeleton", "input": "skeleton_y.json", "output": "x.json"})"), 400);
  EXPECT_EQ(post("/api/run", R"({"task": "grow", "input": "tree_mask.png", "output": "t.glb", "species": "a.json"})"),
            400);  // presets only
  EXPECT_EQ(get_status("/api/job?id=abc"), 400);
  EXPECT_EQ(get_status("/api/job?id=12345"), 404);
  // Still serving.
  EXPECT_EQ(get_status("/api/files"), 200);
}

TEST_F(ViewServerTest, RefusesOtherHostsAndOrigins) {
  start();
  const std::string evil = raw("GET /api/files HTTP/1.1\r\nHost: evil.example\r\nConnection: close\r\n\r\n");
  EXPECT_EQ(evil.substr(0, 12), "HTTP/1.1 403");
  httplib::Headers h = {{"Origin", "http://evil.example"}};
  auto r = client_->Post("/api/save", h, R"({"skeleton": "skeleton_y.json", "edits": {"edits": []}, "output": "a.json"})",
                         "application/json");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 403);
  EXPECT_FALSE(fs::exists(dir_ / "out" / "a.json"));
}

TEST_F(ViewServerTest, EditsPreviewAsDraftsAndSaveReproducesTreereconEdit) {
  start();
  const nlohmann::json edits = {{"edits",
                                 {{{"op", "split"}, {"node", 6}},
                                  {{"op", "connect"}, {"a", 5}, {"b", 6}},
                                  {{"op", "drag"}, {"node", 3}, {"to", {0.1, 0.0, 1.2}}},
                                  {{"op", "extend"}, {"node", 9}, {"points", {{-0.9, 0.0, 2.4}}}}}}};
  // After the split alone the draft floats a part (the page shows it) though it is no skeleton yet.
  auto part = client_->Post("/api/edit",
                            nlohmann::json{{"skeleton", "skeleton_y.json"}, {"edits", {{"edits", {edits["edits"][0]}}}}}.dump(),
                            "application/json");
  ASSERT_TRUE(part);
  ASSERT_EQ(part->status, 200) << part->body;
  const auto draft = nlohmann::json::parse(part->body)["draft"];
  const Skeleton original = read_skeleton((dir_ / "skeleton_y.json").string());
  EXPECT_EQ(draft["nodes"].size(), original.size());
  for (const auto& n : draft["nodes"])
    if (n["id"] == 6) {
      EXPECT_EQ(n["parent"], -1);
    }
  auto save = client_->Post("/api/save",
                            nlohmann::json{{"skeleton", "skeleton_y.json"}, {"edits", edits}, {"output", "y_edited.json"}}.dump(),
                            "application/json");
  ASSERT_TRUE(save);
  ASSERT_EQ(save->status, 200) << save->body;
  const auto j = nlohmann::json::parse(save->body);
  EXPECT_EQ(j["script"], "y_edited.edits.json");
  EXPECT_EQ(j["skeleton"], "y_edited.json");
  // The saved script, applied by the library as `treerecon edit` does, gives the saved skeleton.
  const Skeleton again = apply_edit_file(original, (dir_ / "out" / "y_edited.edits.json").string());
  const Skeleton saved = read_skeleton((dir_ / "out" / "y_edited.json").string());
  ASSERT_EQ(again.size(), saved.size());
  EXPECT_EQ(again.size(), original.size() + 1);
  for (int i = 0; i < static_cast<int>(again.size()); ++i) {
    EXPECT_NEAR((again.node(i).position - saved.node(i).position).norm(), 0.0, 1e-9);
    EXPECT_EQ(again.node(i).parent, saved.node(i).parent);
  }
  // The written files are listed and served now.
  EXPECT_EQ(get_status("/api/raw?name=y_edited.edits.json"), 200);
  EXPECT_EQ(get_status("/api/skeleton?name=y_edited.json"), 200);
  // A script that leaves a part floating cannot be saved.
  auto floating = client_->Post("/api/save",
                                nlohmann::json{{"skeleton", "skeleton_y.json"},
                                               {"edits", {{"edits", {edits["edits"][0]}}}},
                                               {"output", "bad.json"}}
                                    .dump(),
                                "application/json");
  ASSERT_TRUE(floating);
  EXPECT_EQ(floating->status, 422);
  EXPECT_NE(floating->body.find("after the last edit"), std::string::npos) << floating->body;
}

TEST_F(ViewServerTest, RunsWithProgressPolling) {
  start();
  // A small cloud written beside the others, uploaded, then cleaned in a run.
  std::string xyz;
  for (int i = 0; i < 400; ++i) xyz += std::to_string(0.01 * (i % 20)) + " " + std::to_string(0.01 * (i / 20)) + " " + std::to_string(0.002 * i) + "\n";
  auto up = client_->Post("/api/upload?name=grid.xyz", xyz, "application/octet-stream");
  ASSERT_TRUE(up);
  ASSERT_EQ(up->status, 200) << up->body;
  auto run = client_->Post("/api/run", R"({"task": "clean", "input": "grid.xyz", "output": "grid_clean.ply", "ground": "none", "sor": false, "min_cluster": 0})",
                           "application/json");
  ASSERT_TRUE(run);
  ASSERT_EQ(run->status, 200) << run->body;
  const int id = nlohmann::json::parse(run->body)["job"];
  nlohmann::json job;
  for (int i = 0; i < 200; ++i) {
    auto r = client_->Get(("/api/job?id=" + std::to_string(id)).c_str());
    ASSERT_TRUE(r);
    job = nlohmann::json::parse(r->body);
    if (job["state"] != "running") break;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  ASSERT_EQ(job["state"], "done") << job.dump();
  EXPECT_EQ(job["outputs"], nlohmann::json::array({"grid_clean.ply"}));
  EXPECT_FALSE(job["step"].get<std::string>().empty());
  EXPECT_TRUE(job["report"]["metrics"].is_object());
  EXPECT_TRUE(fs::exists(dir_ / "out" / "grid_clean.ply"));
  EXPECT_EQ(read_point_cloud((dir_ / "out" / "grid_clean.ply").string()).size(), 400u);
  EXPECT_TRUE(job["warnings"].is_array()) << job.dump();
  // An ended run cannot be cancelled; an unknown one is a 404, a malformed id a 400.
  auto cancel = client_->Post("/api/job/cancel", nlohmann::json{{"id", id}}.dump(), "application/json");
  ASSERT_TRUE(cancel);
  ASSERT_EQ(cancel->status, 200) << cancel->body;
  EXPECT_EQ(nlohmann::json::parse(cancel->body)["cancelling"], false);
  auto unknown = client_->Post("/api/job/cancel", R"({"id": 9999})", "application/json");
  ASSERT_TRUE(unknown);
  EXPECT_EQ(unknown->status, 404);
  auto bad = client_->Post("/api/job/cancel", R"({"id": "x"})", "application/json");
  ASSERT_TRUE(bad);
  EXPECT_EQ(bad->status, 400);
}

TEST(ViewAssets, PageIsEmbedded) {
  const auto* index = view_assets::find("/index.html");
  ASSERT_NE(index, nullptr);
  EXPECT_NE(std::string(index->data, index->size).find("importmap"), std::string::npos);
  ASSERT_NE(view_assets::find("/main.js"), nullptr);
#ifdef TREERECON_VIEW_HAS_THREE
  const auto* three = view_assets::find("/three/three.module.min.js");
  ASSERT_NE(three, nullptr);
  EXPECT_GT(three->size, 100000u);
#endif
  EXPECT_EQ(view_assets::find("/../secret"), nullptr);
}

}  // namespace
}  // namespace treerecon
