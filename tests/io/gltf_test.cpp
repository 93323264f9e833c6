#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>

#include <nlohmann/json.hpp>

#include "mesh_fixtures.h"
#include "test_util.h"
#include "treerecon/core/error.h"
#include "treerecon/core/file.h"
#include "treerecon/io/mesh_io.h"

namespace treerecon {
namespace {

namespace fs = std::filesystem;
using test::temp_dir;

// The JSON chunk of a .glb (header: magic, version, length; chunk: length, type, data).
nlohmann::json glb_json(const std::string& path) {
  const auto bytes = read_file_bytes(path);
  EXPECT_GE(bytes.size(), 20u);
  EXPECT_EQ(std::memcmp(bytes.data(), "glTF", 4), 0);
  std::uint32_t length = 0;
  std::memcpy(&length, bytes.data() + 12, 4);
  EXPECT_EQ(std::memcmp(bytes.data() + 16, "JSON", 4), 0);
  return nlohmann::json::parse(bytes.begin() + 20, bytes.begin() + 20 + length);
}

const nlohmann::json& root_node(const nlohmann::json& j) {
  return j["nodes"][j["scenes"][0]["nodes"][0].get<std::size_t>()];
}

TEST(Glb, RoundTripKeepsCountsAttributesAndMaterials) {
  const auto lods = test::tree_lods();
  const std::string path = (temp_dir() / "tree.glb").string();
  write_meshes(path, lods);
  const auto back = read_meshes(path);
  ASSERT_EQ(back.size(), 3u);
  for (std::size_t i = 0; i < 3; ++i) {
    const Mesh& a = lods[i];
    const Mesh& b = back[i];
    EXPECT_EQ(b.name, a.name);
    EXPECT_EQ(b.up, UpAxis::Y);  // glTF coordinates; the root node carries the frame change
    ASSERT_EQ(b.vertex_count(), a.vertex_count());
    ASSERT_EQ(b.triangle_count(), a.triangle_count());
    EXPECT_EQ(b.indices, a.indices);
    for (std::size_t v = 0; v < a.vertex_count(); ++v) {
      ASSERT_EQ(b.positions[v], a.positions[v]) << v;  // float data is stored verbatim
      ASSERT_NEAR((b.normals[v] - a.normals[v]).norm(), 0.0f, 1e-6f) << v;
      ASSERT_EQ(b.uvs[v], a.uvs[v]) << v;
      ASSERT_EQ(b.colors[v], a.colors[v]) << v;
    }
    ASSERT_EQ(b.submeshes.size(), 2u);
    ASSERT_EQ(b.materials.size(), 2u);
    EXPECT_EQ(b.submeshes[0].index_count, a.submeshes[0].index_count);
    EXPECT_EQ(b.submeshes[1].first_index, a.submeshes[1].first_index);
    const Material& bark = b.materials[b.submeshes[0].material];
    const Material& leaves = b.materials[b.submeshes[1].material];
    EXPECT_EQ(bark.name, "bark");
    EXPECT_FLOAT_EQ(bark.base_color[0], 0.3f);
    EXPECT_FLOAT_EQ(bark.roughness, 0.9f);
    EXPECT_EQ(bark.alpha, Material::Alpha::Opaque);
    EXPECT_FALSE(bark.double_sided);
    EXPECT_TRUE(bark.base_color_png.empty());
    EXPECT_EQ(leaves.name, "leaves");
    EXPECT_EQ(leaves.alpha, Material::Alpha::Mask);
    EXPECT_FLOAT_EQ(leaves.alpha_cutoff, 0.4f);
    EXPECT_TRUE(leaves.double_sided);
    EXPECT_EQ(leaves.base_color_png, test::tiny_png());
  }
}

TEST(Glb, ZUpRootRotatesToYUpAndCarriesTheOrigin) {
  const auto lods = test::tree_lods();
  const std::string path = (temp_dir() / "oak.glb").string();
  write_meshes(path, lods);
  const auto j = glb_json(path);
  const auto& root = root_node(j);
  EXPECT_EQ(root["name"], "oak");
  ASSERT_TRUE(root.contains("rotation"));
  EXPECT_NEAR(root["rotation"][0].get<double>(), -std::sqrt(0.5), 1e-15);
  EXPECT_EQ(root["rotation"][1].get<double>(), 0.0);
  EXPECT_EQ(root["rotation"][2].get<double>(), 0.0);
  EXPECT_NEAR(root["rotation"][3].get<double>(), std::sqrt(0.5), 1e-15);
  // (x, y, z) -> (x, z, -y), in double precision.
  EXPECT_EQ(root["translation"][0].get<double>(), 512345.25);
  EXPECT_EQ(root["translation"][1].get<double>(), 312.125);
  EXPECT_EQ(root["translation"][2].get<double>(), -5234567.5);
  ASSERT_EQ(root["children"].size(), 3u);
  for (int i = 0; i < 3; ++i) {
    const auto& child = j["nodes"][root["children"][i].get<std::size_t>()];
    EXPECT_EQ(child["name"], "tree_LOD" + std::to_string(i));
    EXPECT_FALSE(child.contains("translation"));  // same origin as the root
  }
  EXPECT_EQ(j["asset"]["version"], "2.0");
  EXPECT_EQ(j["asset"]["generator"], "treerecon " TREERECON_VERSION);
  // Two materials shared by the three LODs, one embedded texture with a repeating sampler.
  EXPECT_EQ(j["materials"].size(), 2u);
  EXPECT_EQ(j["images"].size(), 1u);
  EXPECT_EQ(j["images"][0]["mimeType"], "image/png");
  EXPECT_EQ(j["samplers"][0]["wrapS"], 10497);
  EXPECT_EQ(j["samplers"][0]["minFilter"], 9987);
  EXPECT_EQ(j["materials"][1]["alphaMode"], "MASK");
  EXPECT_EQ(j["materials"][1]["pbrMetallicRoughness"]["baseColorTexture"]["index"], 0);
  // POSITION min/max are required by the specification.
  const auto& pos = j["accessors"][j["meshes"][0]["primitives"][0]["attributes"]["POSITION"].get<std::size_t>()];
  EXPECT_NEAR(pos["min"][2].get<double>(), 0.0, 1e-9);
  EXPECT_NEAR(pos["max"][2].get<double>(), 3.0, 1e-6);
  const auto& idx = j["accessors"][j["meshes"][0]["primitives"][0]["indices"].get<std::size_t>()];
  EXPECT_EQ(idx["componentType"], 5123);  // uint16: the mesh has fewer than 65536 vertices
}

TEST(Glb, YUpMeshHasNoRotation) {
  auto m = test::tree_mesh("plant", 8, 4, 2);
  m.up = UpAxis::Y;
  m.origin = {1.5, 2.5, -3.0};
  const std::string path = (temp_dir() / "plant.glb").string();
  write_mesh(path, m);
  const auto j = glb_json(path);
  const auto& root = root_node(j);
  EXPECT_FALSE(root.contains("rotation"));
  EXPECT_EQ(root["translation"], (nlohmann::json{1.5, 2.5, -3.0}));
}

TEST(Glb, LargeMeshUsesUint32Indices) {
  Mesh m;
  m.name = "big";
  for (int i = 0; i < 70000; ++i) m.positions.emplace_back(static_cast<float>(i) * 1e-3f, static_cast<float>(i % 2), 0.0f);
  m.indices = {0, 1, 69999, 2, 3, 69998};
  const std::string path = (temp_dir() / "big.glb").string();
  write_mesh(path, m);
  const auto j = glb_json(path);
  const auto& idx = j["accessors"][j["meshes"][0]["primitives"][0]["indices"].get<std::size_t>()];
  EXPECT_EQ(idx["componentType"], 5125);
  const auto back = read_meshes(path);
  ASSERT_EQ(back.size(), 1u);
  EXPECT_EQ(back[0].indices, m.indices);
  EXPECT_EQ(back[0].materials.at(0).name, "default");
}

TEST(Glb, TexturesAreSharedByContent) {
  std::vector<Mesh> meshes{test::tree_mesh("a", 4, 2, 1), test::tree_mesh("b", 4, 2, 1), test::tree_mesh("c", 4, 2, 1)};
  meshes[1].materials[1].name = "needles";
  meshes[1].materials[1].base_color_png.push_back(0);  // other bytes: a second image
  meshes[2].materials[1].name = "leaves_2";            // same bytes as "leaves": same image
  const std::string path = (temp_dir() / "t.glb").string();
  write_meshes(path, meshes);
  const auto j = glb_json(path);
  EXPECT_EQ(j["materials"].size(), 4u);  // bark (shared), leaves, needles, leaves_2
  ASSERT_EQ(j["images"].size(), 2u);
  ASSERT_EQ(j["textures"].size(), 2u);
  auto texture_of = [&](const std::string& name) {
    for (const auto& m : j["materials"]) {
      if (m["name"] == name) return m["pbrMetallicRoughness"]["baseColorTexture"]["index"].get<int>();
    }
    return -1;
  };
  EXPECT_EQ(texture_of("leaves"), 0);
  EXPECT_EQ(texture_of("needles"), 1);
  EXPECT_EQ(texture_of("leaves_2"), 0);
  const auto back = read_meshes(path);
  EXPECT_EQ(back[1].materials[1].base_color_png, meshes[1].materials[1].base_color_png);
}

TEST(Glb, BytesAreDeterministic) {
  const auto dir = temp_dir();  // same file name (the root node is named after it), two folders
  fs::create_directories(dir / "a");
  fs::create_directories(dir / "b");
  write_meshes((dir / "a" / "tree.glb").string(), test::tree_lods());
  write_meshes((dir / "b" / "tree.glb").string(), test::tree_lods());
  EXPECT_EQ(read_file_bytes((dir / "a" / "tree.glb").string()), read_file_bytes((dir / "b" / "tree.glb").string()));
}

TEST(Glb, PassesTheKhronosValidator) {
  const fs::path repo = fs::path(TREERECON_TEST_DATA).parent_path().parent_path();
  if (std::system("command -v node >/dev/null 2>&1") != 0) GTEST_SKIP() << "node is not installed";
  if (!fs::exists(repo / "tools/gltf-validator/node_modules/gltf-validator/package.json")) {
    GTEST_SKIP() << "glTF validator not installed (scripts/validate-gltf.sh installs it)";
  }
  const auto dir = temp_dir();
  const std::string lods = (dir / "tree.glb").string();
  write_meshes(lods, test::tree_lods());
  auto plain = test::tree_mesh("plain", 5, 3, 0);
  plain.uvs.clear();
  plain.colors.clear();
  plain.materials.resize(1);
  plain.up = UpAxis::Y;  // no rotation, translation only
  plain.origin = {10.5, -2.25, 3.0};
  const std::string single = (dir / "plain.glb").string();
  write_mesh(single, plain);
  const std::string out = (dir / "validator.txt").string();
  const std::string cmd = (repo / "scripts/validate-gltf.sh").string() + " " + lods + " " + single + " >" + out + " 2>&1";
  const int status = std::system(cmd.c_str());
  std::ifstream in(out);
  const std::string report((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_EQ(status, 0) << report;
  EXPECT_NE(report.find(lods + ": 0 errors, 0 warnings"), std::string::npos) << report;
  EXPECT_NE(report.find(single + ": 0 errors, 0 warnings"), std::string::npos) << report;
}

TEST(Glb, NonFiniteVertexIsRejectedAndLeavesNoFile) {
  auto lods = test::tree_lods();
  lods[1].positions[3].y() = std::numeric_limits<float>::quiet_NaN();
  const auto dir = temp_dir();
  const std::string path = (dir / "tree.glb").string();
  try {
    write_meshes(path, lods);
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()), path + ": mesh 'tree_LOD1': vertex 3 is not finite");
  }
  EXPECT_TRUE(fs::is_empty(dir));
}

TEST(Glb, MissingFolderIsAnIoErrorAndLeavesNothing) {
  const auto dir = temp_dir();
  const std::string path = (dir / "no" / "such" / "tree.glb").string();
  EXPECT_THROW(write_meshes(path, test::tree_lods()), IoError);
  EXPECT_TRUE(fs::is_empty(dir));
}

TEST(Glb, BadMaterialsAreRejected) {
  auto m = test::tree_mesh("t", 4, 2, 1);
  m.materials[1].base_color_png = {1, 2, 3, 4, 5, 6, 7, 8, 9};
  const std::string path = (temp_dir() / "t.glb").string();
  try {
    write_mesh(path, m);
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(e.detail(), "mesh 't': material 'leaves': the base colour texture is not a PNG image");
  }
  m = test::tree_mesh("t", 4, 2, 1);
  m.materials[0].roughness = 1.5f;
  try {
    write_mesh(path, m);
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(e.detail(), "mesh 't': material 'bark': roughness 1.5 is outside [0, 1]");
  }
  EXPECT_FALSE(fs::exists(path));
}

TEST(Glb, MixedUpAxesAreRejected) {
  auto lods = test::tree_lods();
  lods[2].up = UpAxis::Y;
  try {
    write_meshes((temp_dir() / "t.glb").string(), lods);
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(e.detail(), "mesh 'tree_LOD2': up axis differs from the first mesh's; one file has one frame");
  }
}

TEST(Glb, ReadingBadFilesGivesClearErrors) {
  const auto dir = temp_dir();
  EXPECT_THROW(read_meshes((dir / "missing.glb").string()), IoError);
  const std::string junk = (dir / "junk.glb").string();
  { std::ofstream(junk) << "this is not a glb file at all"; }
  try {
    read_meshes(junk);
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(e.detail(), "not a glTF binary (no 'glTF' header)");
  }
  // A truncated copy of a good file.
  const std::string good = (dir / "good.glb").string();
  write_meshes(good, test::tree_lods());
  auto bytes = read_file_bytes(good);
  bytes.resize(bytes.size() / 2);
  const std::string cut = (dir / "cut.glb").string();
  { std::ofstream(cut, std::ios::binary).write(reinterpret_cast<const char*>(bytes.data()), static_cast<std::streamsize>(bytes.size())); }
  EXPECT_THROW(read_meshes(cut), InputError);
}

// Rebuilds a .glb from its (edited) JSON and the original BIN chunk.
void rewrite_glb_json(const std::string& from, const std::string& to, const nlohmann::json& j) {
  const auto bytes = read_file_bytes(from);
  std::uint32_t json_length = 0;
  std::memcpy(&json_length, bytes.data() + 12, 4);
  std::string text = j.dump();
  while (text.size() % 4) text += ' ';
  std::vector<std::uint8_t> out(bytes.begin(), bytes.begin() + 12);
  const auto n = static_cast<std::uint32_t>(text.size());
  out.insert(out.end(), reinterpret_cast<const std::uint8_t*>(&n), reinterpret_cast<const std::uint8_t*>(&n) + 4);
  out.insert(out.end(), {'J', 'S', 'O', 'N'});
  out.insert(out.end(), text.begin(), text.end());
  out.insert(out.end(), bytes.begin() + 20 + json_length, bytes.end());
  const auto total = static_cast<std::uint32_t>(out.size());
  std::memcpy(out.data() + 8, &total, 4);
  std::ofstream(to, std::ios::binary).write(reinterpret_cast<const char*>(out.data()), static_cast<std::streamsize>(out.size()));
}

TEST(Glb, HostileRangesAreInputErrors) {
  const auto dir = temp_dir();
  const std::string good = (dir / "good.glb").string();
  write_meshes(good, test::tree_lods());
  const auto j = glb_json(good);
  const std::string bad = (dir / "bad.glb").string();
  {
    auto k = j;  // the image's bufferView points far past the buffer
    k["bufferViews"][k["images"][0]["bufferView"].get<std::size_t>()]["byteOffset"] = 4000000000u;
    rewrite_glb_json(good, bad, k);
    try {
      read_meshes(bad);
      FAIL() << "no error";
    } catch (const InputError& e) {
      EXPECT_EQ(e.detail(), "bufferView " + std::to_string(k["images"][0]["bufferView"].get<int>()) + " lies outside its buffer");
    }
  }
  {
    auto k = j;  // an accessor reading past its bufferView
    k["accessors"][0]["count"] = 1000000;
    rewrite_glb_json(good, bad, k);
    try {
      read_meshes(bad);
      FAIL() << "no error";
    } catch (const InputError& e) {
      EXPECT_EQ(e.detail(), "mesh 'tree_LOD0' primitive 0 POSITION reads past the end of its bufferView");
    }
  }
  {
    auto k = j;  // lines instead of triangles
    k["meshes"][0]["primitives"][0]["mode"] = 1;
    rewrite_glb_json(good, bad, k);
    try {
      read_meshes(bad);
      FAIL() << "no error";
    } catch (const InputError& e) {
      EXPECT_EQ(e.detail(), "mesh 'tree_LOD0' primitive 0: mode 1 is not triangles");
    }
  }
}

TEST(MeshIo, DispatchErrorsNameTheFile) {
  const auto dir = temp_dir();
  const auto m = test::tree_mesh("t", 4, 2, 1);
  const std::string stl = (dir / "t.stl").string();
  try {
    write_mesh(stl, m);
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()), stl + ": unknown mesh extension '.stl'; supported: .glb, .obj, .ply");
  }
  const std::string ply = (dir / "t.ply").string();
  try {
    write_meshes(ply, test::tree_lods());
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(e.detail(), "PLY holds one mesh; write .glb or .obj for levels of detail");
  }
  EXPECT_THROW(read_meshes((dir / "t.fbx").string()), InputError);
  try {
    write_meshes((dir / "empty.glb").string(), {});
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(e.detail(), "no mesh to write");
  }
  Mesh empty;
  empty.name = "nothing";
  try {
    write_mesh((dir / "e.obj").string(), empty);
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(e.detail(), "mesh 'nothing': no triangles to write");
  }
  EXPECT_TRUE(fs::is_empty(dir));
}

}  // namespace
}  // namespace treerecon
