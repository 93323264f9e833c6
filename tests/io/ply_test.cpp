#include <gtest/gtest.h>

#include <bit>
#include <fstream>

#include "io/formats.h"
#include "io/ply_format.h"
#include "io/readers.h"
#include "test_util.h"
#include "treerecon/core/error.h"
#include "treerecon/core/file.h"
#include "treerecon/io/point_cloud_io.h"

namespace treerecon {
namespace {

std::string slurp(const std::string& path) {
  const auto b = read_file_bytes(path);
  return {b.begin(), b.end()};
}

PointCloud sample_cloud(std::size_t n, bool attributes) {
  PointCloud c;
  for (std::size_t i = 0; i < n; ++i) {
    const float t = static_cast<float>(i);
    c.positions().emplace_back(0.001f * t, std::sin(t) * 3.0f, 10.0f - 0.01f * t);
    if (attributes) {
      c.normals().push_back(Eigen::Vector3f(std::cos(t), std::sin(t), 0.5f).normalized());
      c.colors().push_back({static_cast<std::uint8_t>(i % 256), static_cast<std::uint8_t>((3 * i) % 256), 7});
      c.intensity().push_back(0.5f * t);
    }
  }
  return c;
}

void expect_same(const PointCloud& a, const PointCloud& b) {
  ASSERT_EQ(a.size(), b.size());
  EXPECT_EQ(a.origin(), b.origin());
  EXPECT_EQ(a.positions(), b.positions());
  EXPECT_EQ(a.normals(), b.normals());
  EXPECT_EQ(a.colors(), b.colors());
  EXPECT_EQ(a.intensity(), b.intensity());
}

TEST(Ply, AsciiCloudWithExtraPropertiesAndElements) {
  const PointCloud c = read_point_cloud(test::fixture("ply/cloud_ascii.ply"));
  ASSERT_EQ(c.size(), 4u);
  EXPECT_EQ(c.origin(), Eigen::Vector3d::Zero());
  EXPECT_EQ(c.positions()[1], Eigen::Vector3f(1.5f, 0, 0));
  EXPECT_EQ(c.positions()[3], Eigen::Vector3f(-1, -2, 3.125f));
  ASSERT_TRUE(c.has_normals());
  EXPECT_EQ(c.normals()[3], Eigen::Vector3f(1, 0, 0));
  ASSERT_TRUE(c.has_colors());
  EXPECT_EQ(c.colors()[0], (Rgb8{255, 0, 0}));
  EXPECT_EQ(c.colors()[3], (Rgb8{10, 20, 30}));
  ASSERT_TRUE(c.has_intensity());
  EXPECT_EQ(c.intensity(), (std::vector<float>{1, 2, 3, 4}));
}

TEST(Ply, HeaderCommentsAndObjInfo) {
  const std::string text = slurp(test::fixture("ply/cloud_ascii.ply"));
  const auto h = io::ply::parse_header(reinterpret_cast<const std::uint8_t*>(text.data()), text.size(), "f");
  EXPECT_EQ(h.encoding, io::ply::Encoding::Ascii);
  ASSERT_EQ(h.comments.size(), 1u);
  EXPECT_EQ(h.comments[0].rfind("hand-written fixture", 0), 0u);
  ASSERT_EQ(h.obj_info.size(), 1u);
  EXPECT_EQ(h.obj_info[0], "scanner none");
  ASSERT_EQ(h.elements.size(), 2u);
  EXPECT_EQ(h.elements[1].name, "camera");
  EXPECT_EQ(h.elements[0].properties.size(), 11u);
}

// Every PLY type under both names, both byte orders, decoded to the exact values.
TEST(Ply, EveryPropertyTypeBothEndians) {
  const std::vector<double> row0 = {1.5, -2.25, 3.0, -128, 255, -32768, 65535, -2147483648.0, 4294967295.0,
                                    127, 0, 32767, 0, 2147483647, 0, 0.125};
  const std::vector<std::string> types = {"float", "double", "float", "char", "uchar", "short", "ushort", "int",
                                          "uint", "char", "uchar", "short", "ushort", "int", "uint", "double"};
  for (const char* name : {"ply/all_types_be.ply", "ply/all_types_le.ply"}) {
    SCOPED_TRACE(name);
    const auto bytes = read_file_bytes(test::fixture(name));
    io::ply::Reader r(bytes.data(), bytes.size(), name);
    const auto& e = r.header().elements.at(0);
    ASSERT_EQ(e.properties.size(), row0.size());
    for (std::size_t i = 0; i < types.size(); ++i) EXPECT_EQ(io::ply::type_name(e.properties[i].type), types[i]);
    r.seek_element(0);
    ASSERT_TRUE(r.next_record());
    for (std::size_t i = 0; i < row0.size(); ++i) EXPECT_EQ(r.value(i), row0[i]) << e.properties[i].name;
    ASSERT_TRUE(r.next_record());
    EXPECT_EQ(r.value(2), 6.5);
    EXPECT_FALSE(r.next_record());

    const PointCloud c = read_point_cloud(test::fixture(name));
    ASSERT_EQ(c.size(), 2u);
    EXPECT_EQ(c.positions()[0], Eigen::Vector3f(1.5f, -2.25f, 3.0f));
    EXPECT_FALSE(c.has_colors());
  }
}

TEST(Ply, BigEndianGeoreferencedUshortColours) {
  const PointCloud c = read_point_cloud(test::fixture("ply/cloud_be.ply"));
  ASSERT_EQ(c.size(), 3u);
  EXPECT_EQ(c.origin(), Eigen::Vector3d(512346, 5412346, 401));
  EXPECT_NEAR(c.world(0).x(), 512345.678, 1e-6);
  EXPECT_NEAR(c.world(0).y(), 5412345.678, 1e-6);
  EXPECT_NEAR(c.world(1).x(), 512345.679, 1e-6);
  EXPECT_NEAR(c.world(1).y(), 5412345.680, 1e-6);
  EXPECT_EQ(c.colors()[0], (Rgb8{255, 128, 0}));
  EXPECT_EQ(c.colors()[1], (Rgb8{1, 2, 4}));
  EXPECT_EQ(c.normals()[1], Eigen::Vector3f(0, 1, 0));
  EXPECT_EQ(c.intensity(), (std::vector<float>{10, 20, 30}));
}

TEST(Ply, CloudRoundTripIsExact) {
  const auto dir = test::temp_dir();
  for (bool attributes : {false, true}) {
    const PointCloud c = sample_cloud(1000, attributes);
    const std::string path = (dir / "c.ply").string();
    write_point_cloud(path, c);
    EXPECT_EQ(slurp(path).rfind("ply\nformat binary_little_endian 1.0\n", 0), 0u);
    expect_same(read_point_cloud(path), c);
  }
}

TEST(Ply, GeoreferencedCloudKeepsMillimetres) {
  PointCloud c;
  c.set_origin({512345, 5412345, 401});
  c.add_world({512345.678, 5412345.678, 401.234});
  c.add_world({512345.679, 5412345.677, 401.235});
  const std::string path = (test::temp_dir() / "geo.ply").string();
  write_point_cloud(path, c);
  EXPECT_NE(slurp(path).find("property double x"), std::string::npos);
  const PointCloud back = read_point_cloud(path);
  ASSERT_EQ(back.size(), 2u);
  for (std::size_t i = 0; i < 2; ++i) EXPECT_LT((back.world(i) - c.world(i)).norm(), 1e-5);
  EXPECT_NEAR(back.world(1).x() - back.world(0).x(), 0.001, 1e-5);
}

Mesh sample_mesh() {
  Mesh m;
  m.positions = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0.5f}};
  m.normals = {{0, 0, 1}, {0, 0, 1}, {0, 0, 1}, {0, 0.6f, 0.8f}};
  m.uvs = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};
  m.colors = {{255, 0, 0, 255}, {0, 255, 0, 128}, {0, 0, 255, 0}, {1, 2, 3, 4}};
  m.indices = {0, 1, 2, 0, 2, 3};
  return m;
}

TEST(Ply, MeshAsciiPolygonsTexturesFloatColours) {
  const auto meshes = io::read_ply_meshes(test::fixture("ply/mesh_ascii.ply"));
  ASSERT_EQ(meshes.size(), 1u);
  const Mesh& m = meshes[0];
  EXPECT_EQ(m.name, "mesh_ascii");
  ASSERT_EQ(m.vertex_count(), 5u);
  EXPECT_EQ(m.indices, (std::vector<std::uint32_t>{0, 1, 2, 0, 2, 3, 0, 1, 4}));
  ASSERT_EQ(m.uvs.size(), 5u);
  EXPECT_EQ(m.uvs[2], Eigen::Vector2f(1, 0));  // file (1, 1): v flipped to the glTF convention
  ASSERT_EQ(m.colors.size(), 5u);
  EXPECT_EQ(m.colors[0], (Rgba8{255, 0, 0, 255}));
  EXPECT_EQ(m.colors[4], (Rgba8{128, 128, 128, 255}));
  EXPECT_TRUE(m.normals.empty());
}

TEST(Ply, MeshRoundTripIsExact) {
  const std::string path = (test::temp_dir() / "m.ply").string();
  const Mesh m = sample_mesh();
  io::write_ply_mesh(path, m);
  const std::string text = slurp(path);
  EXPECT_NE(text.find("property list uchar uint vertex_indices"), std::string::npos);
  EXPECT_NE(text.find("property float texture_u"), std::string::npos);
  EXPECT_NE(text.find("property uchar alpha"), std::string::npos);
  const Mesh back = io::read_ply_meshes(path).at(0);
  EXPECT_EQ(back.positions, m.positions);
  EXPECT_EQ(back.normals, m.normals);
  EXPECT_EQ(back.uvs, m.uvs);
  EXPECT_EQ(back.colors, m.colors);
  EXPECT_EQ(back.indices, m.indices);
  EXPECT_EQ(back.origin, Eigen::Vector3d::Zero());
}

TEST(Ply, GeoreferencedMeshIsWrittenInDouble) {
  Mesh m = sample_mesh();
  m.origin = {512345.0, 5412345.0, 400.0};
  const std::string path = (test::temp_dir() / "geo_mesh.ply").string();
  io::write_ply_mesh(path, m);
  EXPECT_NE(slurp(path).find("property double x"), std::string::npos);
  const Mesh back = io::read_ply_meshes(path).at(0);
  ASSERT_EQ(back.vertex_count(), 4u);
  for (std::size_t i = 0; i < 4; ++i) {
    const Eigen::Vector3d a = m.origin + m.positions[i].cast<double>();
    const Eigen::Vector3d b = back.origin + back.positions[i].cast<double>();
    EXPECT_LT((a - b).norm(), 1e-6);
  }
}

// A big-endian mesh with a list property, built byte by byte.
TEST(Ply, BigEndianFaceList) {
  std::string s = "ply\nformat binary_big_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                  "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n";
  auto put_be = [&s](auto v) {
    auto u = std::bit_cast<std::conditional_t<sizeof(v) == 4, std::uint32_t, std::uint8_t>>(v);
    if constexpr (sizeof(v) == 4) u = __builtin_bswap32(u);
    s.append(reinterpret_cast<const char*>(&u), sizeof(u));
  };
  for (float v : {0.f, 0.f, 0.f, 1.f, 0.f, 0.f, 0.f, 2.f, 0.f}) put_be(v);
  put_be(std::uint8_t{3});
  for (std::int32_t i : {2, 0, 1}) put_be(i);
  const auto meshes = io::parse_ply_meshes(reinterpret_cast<const std::uint8_t*>(s.data()), s.size(), "be.ply");
  EXPECT_EQ(meshes.at(0).indices, (std::vector<std::uint32_t>{2, 0, 1}));
  EXPECT_EQ(meshes.at(0).positions[2], Eigen::Vector3f(0, 2, 0));
}

TEST(Ply, SkeletonAsciiRootIsLowestNode) {
  const Skeleton s = io::read_ply_skeleton(test::fixture("ply/skeleton_ascii.ply"));
  ASSERT_EQ(s.size(), 5u);
  EXPECT_EQ(s.root(), 2);
  EXPECT_EQ(s.node(0).parent, 2);
  EXPECT_EQ(s.node(4).parent, 0);
  EXPECT_EQ(s.node(1).parent, 4);
  EXPECT_EQ(s.node(3).parent, 4);
  EXPECT_FLOAT_EQ(static_cast<float>(s.node(2).radius), 0.12f);
  EXPECT_EQ(s.tip_count(), 2);
}

TEST(Ply, SkeletonRoundTripIsExact) {
  Skeleton s;
  // The root is not the lowest node: the parent property keeps it.
  const int root = s.add_node({512345.678, 5412345.678, 400.5}, 0.2, -1);
  const int a = s.add_node({512345.678, 5412345.678, 401.5}, 0.15, root);
  s.add_node({512345.0, 5412345.0, 399.0}, 0.05, root);
  s.add_node({512346.1, 5412345.9, 402.0}, 0.1, a);
  s.add_node({512345.2, 5412346.3, 402.2}, 0.1, a);
  const std::string path = (test::temp_dir() / "s.ply").string();
  io::write_ply_skeleton(path, s);
  const std::string text = slurp(path);
  EXPECT_NE(text.find("element edge 4\nproperty int vertex1\nproperty int vertex2\n"), std::string::npos);
  const Skeleton back = io::read_ply_skeleton(path);
  ASSERT_EQ(back.size(), s.size());
  EXPECT_EQ(back.root(), root);
  for (std::size_t i = 0; i < s.size(); ++i) {
    EXPECT_EQ(back.nodes()[i].position, s.nodes()[i].position);
    EXPECT_EQ(back.nodes()[i].radius, s.nodes()[i].radius);
    EXPECT_EQ(back.nodes()[i].parent, s.nodes()[i].parent);
  }
}

// Without the parent property (as CloudCompare/MeshLab would save it) the edges rebuild the tree.
TEST(Ply, SkeletonFromEdgesOnly) {
  const std::string s =
      "ply\nformat ascii 1.0\ncomment up y\nelement vertex 3\nproperty double x\nproperty double y\nproperty double z\n"
      "element edge 2\nproperty uint vertex1\nproperty uint vertex2\nend_header\n0 5 0\n0 -1 0\n0 2 0\n1 2\n0 2\n";
  const Skeleton k = io::parse_ply_skeleton(reinterpret_cast<const std::uint8_t*>(s.data()), s.size(), "s.ply");
  EXPECT_EQ(k.up(), UpAxis::Y);
  EXPECT_EQ(k.root(), 1);
  EXPECT_EQ(k.node(2).parent, 1);
  EXPECT_EQ(k.node(0).parent, 2);
  EXPECT_EQ(k.node(0).radius, 0.0);
}

TEST(Ply, ErrorsNameElementAndIndex) {
  auto parse = [](const std::string& s) {
    return io::parse_ply_point_cloud(reinterpret_cast<const std::uint8_t*>(s.data()), s.size(), "x.ply");
  };
  const std::string head = "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\n";
  EXPECT_THROW(
      {
        try {
          parse(head + "end_header\n1 2 3\n4 5\n");
        } catch (const InputError& e) {
          EXPECT_STREQ(e.what(), "x.ply: truncated: the header promises 2 vertex records but the file ends in vertex 1");
          throw;
        }
      },
      InputError);
  EXPECT_THROW(
      {
        try {
          parse("ply\nformat binary_middle_endian 1.0\nend_header\n");
        } catch (const InputError& e) {
          EXPECT_STREQ(e.what(), "x.ply: header line 2: unknown format 'binary_middle_endian' (expected ascii, "
                                 "binary_little_endian or binary_big_endian)");
          throw;
        }
      },
      InputError);
  EXPECT_THROW(
      {
        try {
          parse(head + "property quad w\nend_header\n");
        } catch (const InputError& e) {
          EXPECT_STREQ(e.what(), "x.ply: header line 7: unknown property type 'quad'");
          throw;
        }
      },
      InputError);
  EXPECT_THROW(parse("solid cube\n"), InputError);
}

TEST(Ply, DropNonFiniteCounts) {
  const std::string s = "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
                        "end_header\n1 2 3\nnan 0 0\n4 5 -inf\n";
  ReadStats stats;
  const PointCloud c = io::parse_ply_point_cloud(reinterpret_cast<const std::uint8_t*>(s.data()), s.size(), "d.ply",
                                                 ReadOptions{.drop_non_finite = true}, &stats);
  EXPECT_EQ(c.size(), 1u);
  EXPECT_EQ(stats.dropped_non_finite, 2u);
}

}  // namespace
}  // namespace treerecon
