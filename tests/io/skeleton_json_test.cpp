#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "test_util.h"
#include "treerecon/core/error.h"
#include "treerecon/io/skeleton_io.h"

namespace treerecon {
namespace {

namespace fs = std::filesystem;
using test::fixture;
using test::temp_dir;

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

Skeleton y_tree() {
  Skeleton s;
  const int n0 = s.add_node({0, 0, 0}, 0.2, -1);
  const int n1 = s.add_node({0, 0, 1.25}, 0.15, n0);
  s.add_node({0.3, 0.1, 2.0}, 0.1, n1);
  s.add_node({-0.4, 1.0 / 3.0, 1.9}, 0.04, n1);
  return s;
}

TEST(SkeletonJson, WritesOneNodePerLine) {
  const std::string path = (temp_dir() / "s.json").string();
  write_skeleton(path, y_tree());
  EXPECT_EQ(slurp(path),
            "{\n"
            "  \"up\": \"z\",\n"
            "  \"nodes\": [\n"
            "    {\"id\": 0, \"parent\": -1, \"position\": [0, 0, 0], \"radius\": 0.2},\n"
            "    {\"id\": 1, \"parent\": 0, \"position\": [0, 0, 1.25], \"radius\": 0.15},\n"
            "    {\"id\": 2, \"parent\": 1, \"position\": [0.3, 0.1, 2], \"radius\": 0.1},\n"
            "    {\"id\": 3, \"parent\": 1, \"position\": [-0.4, 0.3333333333333333, 1.9], \"radius\": 0.04}\n"
            "  ]\n"
            "}\n");
}

TEST(SkeletonJson, RoundTripIsExact) {
  Skeleton s = y_tree();
  s.set_up(UpAxis::Y);
  const std::string path = (temp_dir() / "s.json").string();
  write_skeleton(path, s);
  const Skeleton back = read_skeleton(path);
  ASSERT_EQ(back.size(), s.size());
  EXPECT_EQ(back.up(), UpAxis::Y);
  EXPECT_EQ(back.root(), 0);
  for (std::size_t i = 0; i < s.size(); ++i) {
    EXPECT_EQ(back.nodes()[i].position, s.nodes()[i].position);
    EXPECT_EQ(back.nodes()[i].radius, s.nodes()[i].radius);
    EXPECT_EQ(back.nodes()[i].parent, s.nodes()[i].parent);
  }
}

TEST(SkeletonJson, ArbitraryIdsMapToIndicesInFileOrder) {
  const Skeleton s = read_skeleton(fixture("skeleton_ids.json"));
  ASSERT_EQ(s.size(), 4u);
  EXPECT_EQ(s.up(), UpAxis::Y);
  EXPECT_EQ(s.root(), 1);              // id 10
  EXPECT_EQ(s.node(0).parent, 2);      // id 30 -> id 20
  EXPECT_EQ(s.node(2).parent, 1);      // id 20 -> id 10
  EXPECT_EQ(s.node(3).parent, 2);      // id 40 -> id 20
  EXPECT_EQ(s.node(0).position, Eigen::Vector3d(0.1, 2.0, 0.0));
  EXPECT_DOUBLE_EQ(s.node(3).radius, 0.03);
  EXPECT_EQ(s.tip_count(), 2);
}

void expect_bad(const std::string& name, const std::string& detail) {
  const std::string path = fixture("bad/" + name);
  try {
    read_skeleton(path);
    ADD_FAILURE() << name << ": no error";
  } catch (const InputError& e) {
    EXPECT_EQ(std::string(e.what()), path + ": " + detail) << name;
  }
}

TEST(SkeletonJsonBad, Cycle) { expect_bad("cycle.json", "the parent links form a cycle: 2 -> 3 -> 2 (node -> parent)"); }
TEST(SkeletonJsonBad, TwoRoots) { expect_bad("two_roots.json", "several roots: node 0 and node 5 both have parent -1"); }
TEST(SkeletonJsonBad, NegativeRadius) { expect_bad("negative_radius.json", "node 7: negative radius -0.25"); }
TEST(SkeletonJsonBad, NotJson) {
  expect_bad("not_json.json",
             "not JSON (byte 2): parse error at line 1, column 2: syntax error while parsing value - invalid "
             "literal; last read: 'no'");
}
TEST(SkeletonJsonBad, MissingParent) { expect_bad("missing_parent.json", "node 4: parent 9 does not exist"); }
TEST(SkeletonJsonBad, DuplicateId) { expect_bad("duplicate_id.json", "nodes[2]: duplicate id 3 (also nodes[1])"); }
TEST(SkeletonJsonBad, PositionNot3) {
  expect_bad("position_not_3.json", "node 1: \"position\" must be 3 numbers [x, y, z]");
}
TEST(SkeletonJsonBad, EmptyNodes) {
  expect_bad("empty_nodes.json", "\"nodes\" is empty: a skeleton needs at least one node");
}
TEST(SkeletonJsonBad, Infinite) { expect_bad("inf.json", "line 4: number 1e999 is too large (not finite)"); }

TEST(SkeletonJsonBad, OtherShapes) {
  const auto dir = temp_dir();
  const std::string path = (dir / "s.json").string();
  auto expect_detail = [&](const std::string& text, const std::string& detail) {
    std::ofstream(path, std::ios::binary) << text;
    try {
      read_skeleton(path);
      ADD_FAILURE() << "no error for " << text;
    } catch (const InputError& e) {
      EXPECT_EQ(e.detail(), detail) << text;
    }
  };
  expect_detail("[1, 2]", "expected a JSON object with a \"nodes\" array");
  expect_detail("{\"node\": []}", "no \"nodes\" array");
  expect_detail("{\"nodes\": [{\"id\": 0, \"parent\": -1, \"radius\": 1}]}", "node 0: no \"position\"");
  expect_detail("{\"nodes\": [{\"id\": 0, \"parent\": -1, \"position\": [0, 0, 0]}]}", "node 0: no \"radius\"");
  expect_detail("{\"nodes\": [{\"id\": 0.5, \"parent\": -1, \"position\": [0, 0, 0], \"radius\": 1}]}",
                "nodes[0]: \"id\" must be an integer");
  expect_detail("{\"nodes\": [{\"id\": 0, \"parent\": 0, \"position\": [0, 0, 0], \"radius\": 1}]}",
                "node 0 is its own parent");
  expect_detail("{\"nodes\": [{\"id\": 0, \"parent\": 1, \"position\": [0, 0, 0], \"radius\": 1},"
                " {\"id\": 1, \"parent\": 0, \"position\": [0, 0, 1], \"radius\": 1}]}",
                "no root (no node has parent -1): the parent links form a cycle: 0 -> 1 -> 0 (node -> parent)");
  expect_detail("{\"up\": \"x\", \"nodes\": []}", "\"up\" must be \"z\" or \"y\"");
  expect_detail("{\"nodes\": [{\"id\": 0, \"parent\": -1, \"position\": [0, \"a\", 0], \"radius\": 1}]}",
                "node 0: \"position\" must be 3 numbers [x, y, z]");
  expect_detail("", "not JSON (byte 1): parse error at line 1, column 1: syntax error while parsing value - "
                    "unexpected end of input; expected '[', '{', or a literal");
}

TEST(SkeletonIo, DispatchAndWriteFailuresLeaveNoFile) {
  const auto dir = temp_dir();
  EXPECT_THROW(read_skeleton((dir / "missing.json").string()), IoError);
  try {
    read_skeleton((dir / "s.csv").string());
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(e.detail(), "unknown skeleton extension '.csv'; supported: .json, .ply");
  }
  Skeleton bad;
  const int r = bad.add_node({0, 0, 0}, 0.1, -1);
  bad.add_node({0, 0, 1}, -1.0, r);
  try {
    write_skeleton((dir / "bad.json").string(), bad);
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(e.detail(), "node 1: negative radius -1.000000");
  }
  EXPECT_THROW(write_skeleton((dir / "no" / "s.json").string(), y_tree()), IoError);
  EXPECT_TRUE(fs::is_empty(dir));
}

}  // namespace
}  // namespace treerecon
