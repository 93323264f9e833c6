#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "mesh_fixtures.h"
#include "test_util.h"
#include "treerecon/core/error.h"
#include "treerecon/core/file.h"
#include "treerecon/io/mesh_io.h"

namespace treerecon {
namespace {

namespace fs = std::filesystem;
using test::temp_dir;

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

void write_text(const fs::path& p, const std::string& text) { std::ofstream(p, std::ios::binary) << text; }

// World position of each triangle corner, so meshes compare independent of vertex order.
std::vector<Eigen::Vector3d> corners(const Mesh& m) {
  std::vector<Eigen::Vector3d> out;
  for (auto i : m.indices) out.push_back(m.origin + m.positions[i].cast<double>());
  return out;
}

TEST(Obj, RoundTripKeepsCountsPositionsAndMaterials) {
  auto lods = test::tree_lods();
  for (auto& m : lods) m.origin.setZero();
  const auto dir = temp_dir();
  const std::string path = (dir / "tree.obj").string();
  write_meshes(path, lods);
  const auto back = read_meshes(path);
  ASSERT_EQ(back.size(), 3u);
  for (std::size_t i = 0; i < 3; ++i) {
    const Mesh& a = lods[i];
    const Mesh& b = back[i];
    EXPECT_EQ(b.name, a.name);
    ASSERT_EQ(b.vertex_count(), a.vertex_count());
    ASSERT_EQ(b.triangle_count(), a.triangle_count());
    EXPECT_TRUE(b.origin.isZero());
    const auto ca = corners(a), cb = corners(b);
    for (std::size_t k = 0; k < ca.size(); ++k) ASSERT_LT((ca[k] - cb[k]).norm(), 1e-6) << k;
    for (std::size_t k = 0; k < a.indices.size(); ++k) {
      ASSERT_LT((a.uvs[a.indices[k]] - b.uvs[b.indices[k]]).norm(), 1e-6f);
      ASSERT_LT((a.normals[a.indices[k]] - b.normals[b.indices[k]]).norm(), 1e-6f);
      const Rgba8 ca8 = a.colors[a.indices[k]], cb8 = b.colors[b.indices[k]];
      ASSERT_EQ((Rgb8{ca8[0], ca8[1], ca8[2]}), (Rgb8{cb8[0], cb8[1], cb8[2]}));  // alpha is not kept
    }
    ASSERT_EQ(b.submeshes.size(), 2u);
    EXPECT_EQ(b.submeshes[0].index_count, a.submeshes[0].index_count);
    const Material& bark = b.materials[b.submeshes[0].material];
    const Material& leaves = b.materials[b.submeshes[1].material];
    EXPECT_EQ(bark.name, "bark");
    EXPECT_FLOAT_EQ(bark.base_color[1], 0.2f);
    EXPECT_FLOAT_EQ(bark.roughness, 0.9f);
    EXPECT_EQ(bark.alpha, Material::Alpha::Opaque);
    EXPECT_EQ(leaves.name, "leaves");
    EXPECT_EQ(leaves.alpha, Material::Alpha::Mask);
    EXPECT_EQ(leaves.base_color_png, test::tiny_png());
  }
  // The OBJ names its MTL; textures sit beside it; nothing else is written.
  std::vector<std::string> files;
  for (const auto& e : fs::directory_iterator(dir)) files.push_back(e.path().filename().string());
  std::sort(files.begin(), files.end());
  EXPECT_EQ(files, (std::vector<std::string>{"tree.mtl", "tree.obj", "tree_leaves.png"}));
}

TEST(Obj, GeoreferencedOriginIsWrittenInDouble) {
  const auto lods = test::tree_lods();  // origin (512345.25, 5234567.5, 312.125)
  const std::string path = (temp_dir() / "geo.obj").string();
  write_mesh(path, lods[2]);
  const std::string text = slurp(path);
  // First vertex: (0.2, 0, 0) relative, summed in double.
  EXPECT_NE(text.find("\nv 512345.450000003 5234567.5 312.125 0.3529412 0.23529412 0.11764706\n"), std::string::npos) << text.substr(0, 200);
  const auto back = read_meshes(path);
  ASSERT_EQ(back.size(), 1u);
  EXPECT_EQ(back[0].origin, Eigen::Vector3d(512345, 5234567, 312));
  const auto ca = corners(lods[2]), cb = corners(back[0]);
  ASSERT_EQ(ca.size(), cb.size());
  for (std::size_t k = 0; k < ca.size(); ++k) ASSERT_LT((ca[k] - cb[k]).norm(), 1e-6) << k;
}

TEST(Obj, FileAndMtlContents) {
  auto m = test::tree_mesh("trunk", 3, 1, 1);
  m.name = "my trunk";  // whitespace cannot appear in OBJ names
  const auto dir = temp_dir();
  write_mesh((dir / "t.obj").string(), m);
  const std::string obj = slurp(dir / "t.obj");
  EXPECT_EQ(obj.rfind("# treerecon " TREERECON_VERSION "\nmtllib t.mtl\no my_trunk\nv 0.2 0 0 0.3529412 0.23529412 0.11764706\n", 0), 0u) << obj;
  EXPECT_NE(obj.find("\nvt 0 1\n"), std::string::npos);  // u 0, v 0 in glTF's convention
  EXPECT_NE(obj.find("\nvn 1 0 0\n"), std::string::npos);
  EXPECT_NE(obj.find("\nusemtl bark\nf 1/1/1 2/2/2 5/5/5\n"), std::string::npos) << obj;
  EXPECT_NE(obj.find("\nusemtl leaves\nf 9/9/9 10/10/10 11/11/11\n"), std::string::npos) << obj;
  EXPECT_EQ(slurp(dir / "t.mtl"),
            "# treerecon " TREERECON_VERSION "\n"
            "\nnewmtl bark\nKa 0 0 0\nKd 0.3 0.2 0.1\nKs 0 0 0\nNs 10\nd 1\nillum 1\nPr 0.9\nPm 0\n"
            "\nnewmtl leaves\nKa 0 0 0\nKd 0.2 0.6 0.15\nKs 0 0 0\nNs 160\nd 1\nillum 1\nPr 0.6\nPm 0\n"
            "map_Kd t_leaves.png\nmap_d t_leaves.png\n");
  const auto png = read_file_bytes((dir / "t_leaves.png").string());
  EXPECT_EQ(png, test::tiny_png());
}

TEST(Obj, ReaderHandlesCornerFormsNegativeIndicesPolygonsAndGroups) {
  const auto dir = temp_dir();
  write_text(dir / "m.obj",
             "# hand-written\n"
             "mtllib missing.mtl\n"
             "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n"
             "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"
             "vn 0 0 1\n"
             "g first\n"
             "usemtl wood\n"
             "f 1/1/1 2/2/1 3/3/1 4/4/1\n"  // quad -> 2 triangles
             "g second\n"
             "v 0 0 1 1 0 0\nv 1 0 1 0 1 0\nv 1 1 1 0 0 1\n"  // with colours
             "f -3//1 -2//1 -1//1\n"
             "usemtl leaf\n"
             "f 5 6 7\n");
  const auto meshes = read_meshes((dir / "m.obj").string());
  ASSERT_EQ(meshes.size(), 2u);
  EXPECT_EQ(meshes[0].name, "first");
  EXPECT_EQ(meshes[0].vertex_count(), 4u);
  EXPECT_EQ(meshes[0].triangle_count(), 2u);
  EXPECT_EQ(meshes[0].uvs.size(), 4u);
  EXPECT_EQ(meshes[0].uvs[2], Eigen::Vector2f(1, 0));  // OBJ v = 1 is glTF v = 0
  EXPECT_EQ(meshes[0].materials.at(0).name, "wood");
  EXPECT_EQ(meshes[1].name, "second");
  // "5 6 7" and "-3//1.." name the same positions but different corners (no normal): 6 vertices.
  EXPECT_EQ(meshes[1].vertex_count(), 6u);
  EXPECT_EQ(meshes[1].triangle_count(), 2u);
  ASSERT_EQ(meshes[1].submeshes.size(), 2u);
  EXPECT_EQ(meshes[1].materials[meshes[1].submeshes[1].material].name, "leaf");
  EXPECT_EQ(meshes[1].positions[0], Eigen::Vector3f(0, 0, 1));
  ASSERT_EQ(meshes[1].colors.size(), 6u);
  EXPECT_EQ(meshes[1].colors[0], (Rgba8{255, 0, 0, 255}));
  EXPECT_EQ(meshes[1].normals.size(), 6u);  // mixed: recomputed for all
}

TEST(Obj, ReaderErrorsNameTheLine) {
  const auto dir = temp_dir();
  const std::string path = (dir / "bad.obj").string();
  auto expect_error = [&](const std::string& text, const std::string& detail) {
    write_text(path, text);
    try {
      read_meshes(path);
      ADD_FAILURE() << "no error for: " << text;
    } catch (const InputError& e) {
      EXPECT_EQ(std::string(e.what()), path + ": " + detail);
    }
  };
  expect_error("v 0 0 0\nv 1 0\n", "line 2: 'v' needs 3 numbers");
  expect_error("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n", "line 4: face refers to vertex 9, but 3 are defined so far");
  expect_error("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 -4\n", "line 4: face refers to vertex -4, but 3 are defined so far");
  expect_error("v 0 0 0\nv 1 nan 0\n", "line 2: vertex is not finite");
  expect_error("v 0 0 0\nv 1 x 0\n", "line 2: vertex: 'x' is not a number");
  expect_error("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 0\n", "line 4: face corner '0': OBJ indices start at 1");
  expect_error("v 0 0 0\nv 1 0 0\nf 1 2\n", "line 3: a face needs at least 3 corners");
  expect_error("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1/a 2 3\n", "line 4: face corner '1/a' is not v, v/vt, v//vn or v/vt/vn");
  expect_error("v 0 0 0\n", "no faces (not an OBJ mesh?)");
  expect_error("", "no faces (not an OBJ mesh?)");
  EXPECT_THROW(read_meshes((dir / "missing.obj").string()), IoError);
}

TEST(Obj, FailuresLeaveNoFiles) {
  const auto dir = temp_dir();
  auto lods = test::tree_lods();
  lods[0].indices.back() = 999999;
  try {
    write_meshes((dir / "t.obj").string(), lods);
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(e.detail(), "mesh 'tree_LOD0': face 1223 refers to vertex 999999 of 699");
  }
  EXPECT_TRUE(fs::is_empty(dir));
  EXPECT_THROW(write_meshes((dir / "missing" / "t.obj").string(), test::tree_lods()), IoError);
  EXPECT_TRUE(fs::is_empty(dir));
}

}  // namespace
}  // namespace treerecon
