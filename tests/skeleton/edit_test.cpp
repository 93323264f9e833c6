#include "treerecon/skeleton/edit.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "test_util.h"
#include "treerecon/core/error.h"
#include "treerecon/io/skeleton_io.h"

namespace treerecon {
namespace {

// Stem 0-1-2, at 2 the stem goes on 3-4 and a branch 5-6 leaves.
Skeleton y_tree() {
  Skeleton s;
  s.add_node({0, 0, 0}, 0.2, -1);
  s.add_node({0, 0, 1}, 0.2, 0);
  s.add_node({0, 0, 2}, 0.15, 1);
  s.add_node({0, 0, 3}, 0.1, 2);
  s.add_node({0, 0, 4}, 0.05, 3);
  s.add_node({1, 0, 3}, 0.05, 2);
  s.add_node({2, 0, 4}, 0.03, 5);
  return s;
}

Skeleton run(const std::string& edits) {
  return apply_edit_script(y_tree(), nlohmann::json::parse(edits), "EDITS.json");
}

std::string error_of(const std::string& edits) {
  try {
    run(edits);
  } catch (const InputError& e) {
    return e.what();
  }
  return "no error";
}

// The node at a position (ids are renumbered in the output), or -1.
int find(const Skeleton& s, const Eigen::Vector3d& p) {
  for (std::size_t i = 0; i < s.size(); ++i) {
    if ((s.node(static_cast<int>(i)).position - p).norm() < 1e-9) return static_cast<int>(i);
  }
  return -1;
}

TEST(SkeletonEdit, DragMovesOneNode) {
  const Skeleton s = run(R"({"edits":[{"op":"drag","node":4,"to":[1,1,4]}]})");
  ASSERT_EQ(s.size(), 7u);
  EXPECT_GE(find(s, {1, 1, 4}), 0);
  EXPECT_GE(find(s, {0, 0, 3}), 0);
}

TEST(SkeletonEdit, BendFallsOffAlongTheCurve) {
  const Skeleton s = run(R"({"edits":[{"op":"bend","node":4,"to":[0.5,0,4],"falloff":1.5}]})");
  EXPECT_GE(find(s, {0.5, 0, 4}), 0);
  // Node 3 is 1 m along the curve: w = (1 + cos(pi / 1.5)) / 2 = 0.25.
  EXPECT_GE(find(s, {0.125, 0, 3}), 0);
  EXPECT_GE(find(s, {0, 0, 2}), 0);  // 2 m away: beyond the falloff
  EXPECT_GE(find(s, {1, 0, 3}), 0);
}

TEST(SkeletonEdit, TrimRemovesEverythingBeyond) {
  const Skeleton s = run(R"({"edits":[{"op":"trim","node":2}]})");
  EXPECT_EQ(s.size(), 3u);
  EXPECT_EQ(s.tip_count(), 1);
  EXPECT_TRUE(s.node(find(s, {0, 0, 2})).children.empty());
}

TEST(SkeletonEdit, DeleteRemovesTheCurveFromItsJunction) {
  const Skeleton s = run(R"({"edits":[{"op":"delete","node":6}]})");
  EXPECT_EQ(s.size(), 5u);
  EXPECT_EQ(find(s, {1, 0, 3}), -1);
  EXPECT_EQ(s.junction_count(), 0);
  EXPECT_EQ(error_of(R"({"edits":[{"op":"delete","node":1}]})"),
            "EDITS.json: edit 1 (delete): node 1 is on the stem below the first junction: deleting its curve would "
            "delete the whole skeleton (use trim)");
}

TEST(SkeletonEdit, SplitThenConnectReattachesThePart) {
  // Cut the branch 5-6 off and hang it, reversed, from the stem tip 4.
  const Skeleton s = run(R"({"edits":[{"op":"split","node":5},{"op":"connect","a":4,"b":6}]})");
  ASSERT_EQ(s.size(), 7u);
  EXPECT_EQ(s.tip_count(), 1);
  const int six = find(s, {2, 0, 4}), five = find(s, {1, 0, 3}), four = find(s, {0, 0, 4});
  EXPECT_EQ(s.node(six).parent, four);
  EXPECT_EQ(s.node(five).parent, six);
  EXPECT_EQ(error_of(R"({"edits":[{"op":"split","node":5}]})"),
            "EDITS.json: after the last edit: node 5 and the nodes beyond it were cut off by split and are not "
            "connected again; connect or delete them");
  // Deleting the floating part is fine.
  EXPECT_EQ(run(R"({"edits":[{"op":"split","node":5},{"op":"delete","node":6}]})").size(), 5u);
}

TEST(SkeletonEdit, ConnectInOneTreeWouldCloseACycle) {
  EXPECT_EQ(error_of(R"({"edits":[{"op":"connect","a":4,"b":6}]})"),
            "EDITS.json: edit 1 (connect): connecting 4 and 6 would create a cycle (both are in the same tree; split "
            "one of them off first)");
  EXPECT_EQ(error_of(R"({"edits":[{"op":"split","node":5},{"op":"connect","a":2,"b":6}]})"),
            "EDITS.json: edit 2 (connect): node 2 is not an end point (it has 2 neighbours)");
}

TEST(SkeletonEdit, ExtendFromATipAndFromTheRoot) {
  const Skeleton s = run(R"({"edits":[{"op":"extend","node":4,"points":[[0,0,5,0.04],[0,0,6]]}]})");
  ASSERT_EQ(s.size(), 9u);
  const int tip = find(s, {0, 0, 6});
  ASSERT_GE(tip, 0);
  EXPECT_DOUBLE_EQ(s.node(tip).radius, 0.05);  // radius defaults to the end node's
  EXPECT_DOUBLE_EQ(s.node(find(s, {0, 0, 5})).radius, 0.04);
  const Skeleton r = run(R"({"edits":[{"op":"extend","node":0,"points":[[0,0,-1,0.3]]}]})");
  EXPECT_EQ(r.node(r.root()).position, Eigen::Vector3d(0, 0, -1));
  EXPECT_EQ(r.size(), 8u);
}

TEST(SkeletonEdit, IdsStayStableThroughTheScript) {
  // After the delete, node 4 still names the old stem tip; the new nodes get ids 7, 8.
  const Skeleton s = run(R"({"edits":[{"op":"delete","node":5},{"op":"extend","node":4,"points":[[0,0,5,0.05],[0,0,6,0.05]]},
                                      {"op":"drag","node":8,"to":[0.2,0,6]}]})");
  EXPECT_GE(find(s, {0.2, 0, 6}), 0);
  EXPECT_EQ(s.size(), 7u);
}

TEST(SkeletonEdit, ErrorsNameTheEditAndTheProblem) {
  EXPECT_EQ(error_of(R"({"edits":[{"op":"drag","node":4,"to":[0,0,0]},{"op":"connect","a":99,"b":6}]})"),
            "EDITS.json: edit 2 (connect): node 99 does not exist");
  EXPECT_EQ(error_of(R"({"edits":[{"op":"delete","node":5},{"op":"drag","node":6,"to":[0,0,0]}]})"),
            "EDITS.json: edit 2 (drag): node 6 does not exist");
  EXPECT_EQ(error_of(R"({"edits":[{"op":"twist","node":1}]})"),
            "EDITS.json: edit 1: unknown op 'twist' (expected drag, bend, connect, extend, split, trim or delete)");
  EXPECT_EQ(error_of(R"({"edits":[{"node":1}]})"), "EDITS.json: edit 1: missing \"op\"");
  EXPECT_EQ(error_of(R"({"edits":[{"op":"bend","node":4,"to":[0,0,4],"falloff":-1}]})"),
            "EDITS.json: edit 1 (bend): falloff must be a positive distance in metres");
  EXPECT_EQ(error_of(R"({"edits":[{"op":"drag","node":4,"to":[0,0]}]})"),
            "EDITS.json: edit 1 (drag): \"to\" must be [x, y, z]");
  EXPECT_EQ(error_of(R"({"edits":[{"op":"extend","node":2,"points":[[0,0,5,0.1]]}]})"),
            "EDITS.json: edit 1 (extend): node 2 is not an end point (it has 3 neighbours)");
  EXPECT_EQ(error_of(R"({"edits":[{"op":"split","node":0}]})"),
            "EDITS.json: edit 1 (split): node 0 is a root: there is no curve above it to cut");
  EXPECT_EQ(error_of(R"({"edits":[{"op":"extend","node":4,"points":[[0,0,5,-1]]}]})"),
            "EDITS.json: edit 1 (extend): point 1 has a negative radius");
  EXPECT_EQ(error_of(R"([1,2])"), "EDITS.json: expected {\"edits\": [...]}");
}

TEST(SkeletonEdit, PureFunctionsLeaveTheInputAlone) {
  const SkeletonDraft d = make_draft(y_tree());
  const SkeletonDraft t = trim(d, 2);
  EXPECT_TRUE(d.nodes[3].alive);
  EXPECT_FALSE(t.nodes[3].alive);
  EXPECT_EQ(draft_to_skeleton(d).size(), 7u);
}

TEST(SkeletonEditCli, AppliesAScriptAndRefusesABadOne) {
  const auto dir = test::temp_dir();
  const std::string in = (dir / "in.json").string(), out = (dir / "out.json").string();
  write_skeleton(in, y_tree());
  {
    std::ofstream(dir / "good.json") << R"({"edits":[{"op":"trim","node":2}]})";
    std::ofstream(dir / "bad.json") << R"({"edits":[{"op":"trim","node":2},{"op":"connect","a":3,"b":99}]})";
  }
  auto r = test::run_cli("edit " + in + " -o " + out + " --edits " + (dir / "good.json").string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(read_skeleton(out).size(), 3u);
  std::filesystem::remove(out);
  r = test::run_cli("edit " + in + " -o " + out + " --edits " + (dir / "bad.json").string());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("bad.json: edit 2 (connect): node 3 does not exist"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(out));
}

}  // namespace
}  // namespace treerecon
