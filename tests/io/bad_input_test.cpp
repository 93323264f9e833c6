// One test per file in tests/data/bad/ (see its README.md): the error names the file and the
// specific reason, with the right exception type.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <string>

#include "io/formats.h"
#include "test_util.h"
#include "treerecon/core/error.h"
#include "treerecon/eval/accuracy.h"
#include "treerecon/io/point_cloud_io.h"

namespace treerecon {
namespace {

enum class Kind { Input, Io };

void expect_error(const std::string& name, const std::string& reason, Kind kind = Kind::Input,
                  const std::function<void(const std::string&)>& read = [](const std::string& p) { (void)read_point_cloud(p); }) {
  const std::string path = test::fixture("bad/" + name);
  try {
    read(path);
    FAIL() << path << ": no error";
  } catch (const InputError& e) {
    EXPECT_EQ(kind, Kind::Input) << e.what();
    EXPECT_EQ(e.file(), path);
    EXPECT_NE(std::string(e.what()).find(path + ": "), std::string::npos) << e.what();
    EXPECT_NE(e.detail().find(reason), std::string::npos) << "got: " << e.what() << "\nwanted: " << reason;
  } catch (const IoError& e) {
    EXPECT_EQ(kind, Kind::Io) << e.what();
    EXPECT_EQ(e.file(), path);
    EXPECT_NE(e.detail().find(reason), std::string::npos) << "got: " << e.what() << "\nwanted: " << reason;
  }
}

void read_mesh(const std::string& p) { (void)io::read_ply_meshes(p); }
void read_skel(const std::string& p) { (void)io::read_ply_skeleton(p); }

TEST(BadInput, TruncatedPly) {
  expect_error("truncated.ply", "truncated: the header promises 10 vertex records (12 bytes each) but the file holds only 8");
}
TEST(BadInput, PlyLyingVertexCount) {
  expect_error("lying_vertex_count.ply",
               "the header promises 1000000000 vertex records (12 bytes each) but the file holds only 3");
}
TEST(BadInput, PlyNoEndHeader) { expect_error("no_end_header.ply", "PLY header has no end_header line"); }
TEST(BadInput, EmptyPly) { expect_error("empty.ply", "empty file"); }
TEST(BadInput, PlyWithoutX) { expect_error("no_x.ply", "vertex element has no x property"); }
TEST(BadInput, PlyNan) { expect_error("nan.ply", "vertex 1: coordinate is not finite (nan)"); }
TEST(BadInput, PlyEmptyCloud) { expect_error("empty_cloud.ply", "no points (the vertex element is empty)"); }
TEST(BadInput, PlyTextInNumber) { expect_error("text_in_ascii.ply", "line 9: vertex 1, property y: 'five' is not a number"); }
TEST(BadInput, PlyFaceIndexOutOfRange) {
  expect_error("bad_face_index.ply", "face 1: vertex index 7 does not exist (the file has 3 vertices)", Kind::Input,
               read_mesh);
}
TEST(BadInput, PlyLyingListCount) {
  expect_error("bad_list_count.ply", "line 13: face 0: list vertex_indices claims 200 entries, more than the rest of the file holds",
               Kind::Input, read_mesh);
}
TEST(BadInput, SkeletonCycle) {
  expect_error("skeleton_cycle.ply", "the edges form a cycle: 3 edges for 3 nodes (a tree has 2)", Kind::Input, read_skel);
}
TEST(BadInput, SkeletonTwoParts) {
  expect_error("skeleton_two_parts.ply",
               "the skeleton has several separate parts: vertex 2 is not connected to the root (vertex 0, the lowest)",
               Kind::Input, read_skel);
}
TEST(BadInput, XyzShortLine) { expect_error("short_line.xyz", "line 3: expected 3 numbers, found 2"); }
TEST(BadInput, XyzTextInNumber) { expect_error("text_in_number.xyz", "line 4, column 2: '1l' is not a number"); }
TEST(BadInput, XyzInf) { expect_error("inf.xyz", "line 2: coordinate is not finite (inf)"); }
TEST(BadInput, XyzNoPoints) { expect_error("empty_cloud.xyz", "no points (the file is empty or holds only comments)"); }
TEST(BadInput, LasBadSignature) { expect_error("bad_signature.las", "not a LAS file (the signature is not 'LASF')"); }
TEST(BadInput, LasTruncated) {
  expect_error("truncated.las", "truncated: the header promises 10 points of 20 bytes but the file holds only 3");
}
TEST(BadInput, LasOffsetPastEnd) {
  expect_error("offset_past_end.las", "offset to point data 5000 is past the end of the file (247 bytes)");
}
TEST(BadInput, LasFormat11) { expect_error("format11.las", "point data record format 11 is not supported (LAS defines 0-10)"); }
TEST(BadInput, LasCompressedBit) {
  expect_error("compressed.las",
               "the point format's compression bit is set (LAZ) but there is no LASzip VLR (user id 'laszip encoded', "
               "record 22204) among the 0 VLRs");
}
TEST(BadInput, EmptyLas) { expect_error("empty.las", "empty file"); }
TEST(BadInput, LazWithoutLaszipVlr) {
  expect_error("tree.laz", "the point format's compression bit is set (LAZ) but there is no LASzip VLR");
}
TEST(BadInput, UnknownExtension) {
  expect_error("cloud.e57", "unknown point-cloud extension '.e57' (supported: .ply .xyz .txt .asc .csv .las .laz)");
}
TEST(BadInput, FolderInsteadOfFile) { expect_error("folder.ply", "is a folder, not a file", Kind::Io); }
TEST(BadInput, MissingFile) { expect_error("does_not_exist.ply", "no such file", Kind::Io); }

// Every file in the corpus is listed, with its expected error, in the corpus README (the CLI
// test runs every file through `treerecon info`).
TEST(BadInput, CorpusIsListedInReadme) {
  std::ifstream in(test::fixture("bad/README.md"));
  const std::string readme((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  int files = 0;
  for (const auto& entry : std::filesystem::directory_iterator(test::fixture("bad"))) {
    const std::string name = entry.path().filename().string();
    if (name == "README.md") continue;
    ++files;
    EXPECT_NE(readme.find("`" + name), std::string::npos) << name << " is not listed in tests/data/bad/README.md";
  }
  EXPECT_GE(files, 30);
}


// Reconstructions given to `treerecon eval` (issue 8).
void read_reconstruction(const std::string& p) { (void)load_reconstruction(p); }
TEST(BadInput, ReconstructionOfUnknownType) {
  expect_error("reconstruction.txt",
               "unknown reconstruction format '.txt' (a mesh .glb .obj .ply, a skeleton .json .ply or a cylinder table .csv)",
               Kind::Input, read_reconstruction);
}
TEST(BadInput, EmptyCylinderTable) { expect_error("empty_qsm.csv", "no cylinders", Kind::Input, read_reconstruction); }
TEST(BadInput, CylinderTableShortRow) {
  expect_error("qsm_short_row.csv", "line 2: expected 17 columns, found 1", Kind::Input, read_reconstruction);
}
TEST(BadInput, EmptySkeletonJson) { expect_error("empty_skeleton.json", "not JSON", Kind::Input, read_reconstruction); }

}  // namespace
}  // namespace treerecon
