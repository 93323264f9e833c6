// Batch manifests, job keys, status files and summaries (include/treerecon/io/batch.h).
#include "treerecon/io/batch.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "test_util.h"
#include "treerecon/core/error.h"

namespace treerecon {
namespace {

namespace fs = std::filesystem;

void write_text(const fs::path& p, const std::string& text) {
  fs::create_directories(p.parent_path());
  std::ofstream(p, std::ios::binary) << text;
}

std::string error_of(const std::string& manifest) {
  try {
    read_batch_manifest(manifest);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST(BatchManifest, HeaderQuotesKindsAndRelativePaths) {
  const fs::path d = test::temp_dir();
  write_text(d / "scans" / "a.las", "x");
  write_text(d / "scans" / "b c.xyz", "x");
  write_text(d / "oak.jpg", "x");
  write_text(d / "m.png", "x");
  write_text(d / "m.csv",
             "\xEF\xBB\xBF# campaign 3\r\n"
             "Input,ID,kind,species,height,seed,options,season\r\n"
             "scans/a.las,,,,,7,--method l1,\r\n"
             "\"scans/b c.xyz\",bc,,,,,,winter\r\n"
             "\n"
             "oak.jpg,oak_1,,oak,12.5,,\"--leaf-density 0.5\",\r\n"
             "m.png,,mask,,8,,,\r\n");
  const BatchManifest m = read_batch_manifest((d / "m.csv").string());
  ASSERT_EQ(m.jobs.size(), 4u);
  EXPECT_EQ(m.jobs[0].id, "a");
  EXPECT_EQ(m.jobs[0].line, 3u);
  EXPECT_EQ(m.jobs[0].kind, BatchJobKind::Scan);
  EXPECT_EQ(fs::path(m.jobs[0].input), (d / "scans" / "a.las").lexically_normal());
  EXPECT_EQ(m.jobs[0].seed, 7u);
  EXPECT_EQ(m.jobs[0].options, (std::vector<std::string>{"--method", "l1"}));
  EXPECT_EQ(m.jobs[1].id, "bc");
  EXPECT_EQ(m.jobs[1].season, "winter");
  EXPECT_EQ(m.jobs[2].kind, BatchJobKind::Photo);
  EXPECT_EQ(m.jobs[2].species, "oak");
  EXPECT_DOUBLE_EQ(*m.jobs[2].height, 12.5);
  EXPECT_EQ(m.jobs[2].options, (std::vector<std::string>{"--leaf-density", "0.5"}));
  EXPECT_EQ(m.jobs[3].kind, BatchJobKind::Mask);
  EXPECT_EQ(m.jobs[3].id, "m");
}

TEST(BatchManifest, PositionalColumnsWithoutHeader) {
  const fs::path d = test::temp_dir();
  write_text(d / "t.ply", "x");
  write_text(d / "p.png", "x");
  write_text(d / "m.csv", "t.ply\np.png,photo,birch,6,3\n");
  const BatchManifest m = read_batch_manifest((d / "m.csv").string());
  ASSERT_EQ(m.jobs.size(), 2u);
  EXPECT_EQ(m.jobs[0].kind, BatchJobKind::Scan);
  EXPECT_FALSE(m.jobs[0].seed);
  EXPECT_EQ(m.jobs[1].species, "birch");
  EXPECT_DOUBLE_EQ(*m.jobs[1].height, 6.0);
  EXPECT_EQ(m.jobs[1].seed, 3u);
}

TEST(BatchManifest, ErrorsNameTheLine) {
  const fs::path d = test::temp_dir();
  write_text(d / "a.xyz", "x");
  write_text(d / "b.png", "x");
  const auto bad = [&](const std::string& name, const std::string& text) {
    write_text(d / name, text);
    return error_of((d / name).string());
  };
  EXPECT_NE(bad("c1.csv", "input,colour\na.xyz,red\n").find("line 1: unknown column 'colour'"), std::string::npos);
  EXPECT_NE(bad("c2.csv", "input\na.xyz\nnope.xyz\n").find("line 3: nope.xyz: no such file"), std::string::npos);
  EXPECT_NE(bad("c3.csv", "input,options\na.xyz,-o x.glb\n").find("line 2: option -o is set by the batch"), std::string::npos);
  EXPECT_NE(bad("c4.csv", "input,id\na.xyz,t\nb.png,t\n").find("line 3: id 't' twice"), std::string::npos);
  EXPECT_NE(bad("c5.csv", "input,height\na.xyz,5\n").find("line 2: height applies to photos"), std::string::npos);
  EXPECT_NE(bad("c6.csv", "input,height\nb.png,-5\n").find("line 2: height '-5' is not a positive number"), std::string::npos);
  EXPECT_NE(bad("c7.csv", "input,seed\nb.png,1.5\n").find("line 2: seed '1.5' is not a whole number"), std::string::npos);
  EXPECT_NE(bad("c8.csv", "input,kind\nb.png,video\n").find("line 2: kind 'video'"), std::string::npos);
  EXPECT_NE(bad("c9.csv", "input,id\na.xyz,../up\n").find("line 2: id '../up' must be"), std::string::npos);
  EXPECT_NE(bad("c10.csv", "input\n\"a.xyz\n").find("line 2: a quoted field is not closed"), std::string::npos);
  EXPECT_NE(bad("c11.csv", "# nothing\n\n").find("no jobs"), std::string::npos);
  EXPECT_NE(bad("c12.csv", std::string("input\na.xyz\0\0\0", 15)).find("binary data"), std::string::npos);
  write_text(d / "a.e57", "x");
  EXPECT_NE(bad("c13.csv", "input\na.e57\n").find("add a kind column"), std::string::npos);
  EXPECT_THROW(read_batch_manifest((d / "absent.csv").string()), IoError);
}

TEST(BatchManifest, SegmentFolderGivesOneScanPerTree) {
  const fs::path d = test::temp_dir() / "trees";
  write_text(d / "plot.csv", "tree_id,file,x,y,z,height,dbh,crown_projection_area,points,found_by\n"
                             "1,tree_0001.las,0,0,0,10,0.3,12,5000,stem\n2,tree_0002.las,5,0,0,9,,10,4000,canopy_top\n");
  write_text(d / "tree_0001.las", "x");
  write_text(d / "tree_0002.las", "x");
  const BatchManifest m = read_batch_manifest(d.string());
  ASSERT_EQ(m.jobs.size(), 2u);
  EXPECT_EQ(m.jobs[1].id, "tree_0002");
  EXPECT_EQ(m.jobs[1].kind, BatchJobKind::Scan);
  EXPECT_EQ(fs::path(m.jobs[1].input), d / "tree_0002.las");
  fs::remove(d / "tree_0002.las");
  EXPECT_NE(error_of(d.string()).find("line 3: "), std::string::npos);
  fs::remove(d / "plot.csv");
  EXPECT_NE(error_of(d.string()).find("no plot.csv"), std::string::npos);
}

TEST(BatchShard, EveryNthJob) {
  std::vector<BatchJob> jobs(7);
  for (std::size_t i = 0; i < jobs.size(); ++i) jobs[i].id = std::to_string(i);
  const auto s = batch_shard(jobs, 1, 3);
  ASSERT_EQ(s.size(), 2u);
  EXPECT_EQ(s[0].id, "1");
  EXPECT_EQ(s[1].id, "4");
  std::size_t total = 0;
  for (std::size_t i = 0; i < 3; ++i) total += batch_shard(jobs, i, 3).size();
  EXPECT_EQ(total, jobs.size());
  EXPECT_THROW(batch_shard(jobs, 3, 3), InputError);
  EXPECT_THROW(batch_shard(jobs, 0, 0), InputError);
}

TEST(BatchKey, ChangesWithBytesArgumentsAndVersion) {
  // FNV-1a 64 test vectors (Fowler-Noll-Vo reference: "" and "a").
  EXPECT_EQ(fnv1a64("", 0), 0xcbf29ce484222325ull);
  EXPECT_EQ(fnv1a64("a", 1), 0xaf63dc4c8601ec8cull);
  const fs::path d = test::temp_dir();
  write_text(d / "a.xyz", "0 0 0\n");
  const std::string p = (d / "a.xyz").string();
  const std::string k = batch_job_key("v1", {"cloud", "{input}"}, p);
  EXPECT_EQ(k.size(), 16u);
  EXPECT_EQ(k, batch_job_key("v1", {"cloud", "{input}"}, p));
  EXPECT_NE(k, batch_job_key("v2", {"cloud", "{input}"}, p));
  EXPECT_NE(k, batch_job_key("v1", {"cloud", "{input}", "--seed", "2"}, p));
  EXPECT_NE(batch_job_key("v1", {"ab", "c"}, p), batch_job_key("v1", {"a", "bc"}, p));
  write_text(d / "a.xyz", "0 0 1\n");
  EXPECT_NE(k, batch_job_key("v1", {"cloud", "{input}"}, p));
  EXPECT_THROW(batch_job_key("v1", {}, (d / "absent").string()), IoError);
}

TEST(BatchStatus, RoundTripAndSummary) {
  const fs::path d = test::temp_dir();
  BatchJobStatus s;
  s.id = "t1";
  s.input = "/data/t1.las";
  s.kind = "scan";
  s.key = "0123456789abcdef";
  s.version = "treerecon 0.1.0";
  s.state = "done";
  s.seconds = 1.25;
  s.cpu_seconds = 2.5;
  s.peak_rss_mb = 30;
  s.outputs = {"t1.glb", "t1.csv", "t1_tree.csv", "report.json"};
  fs::create_directories(d / "t1");
  write_batch_job_status((d / "t1" / "status.json").string(), s);
  write_text(d / "t1" / "t1_tree.csv", "quantity,value\ntotal_volume_m3,0.5\ntree_height_m,12\ndbh_m,0.3\ncrown_base_height_m,NaN\n");
  const auto r = read_batch_job_status((d / "t1" / "status.json").string());
  ASSERT_TRUE(r);
  EXPECT_EQ(r->key, s.key);
  EXPECT_EQ(r->outputs, s.outputs);
  EXPECT_DOUBLE_EQ(r->seconds, 1.25);
  EXPECT_FALSE(read_batch_job_status((d / "absent.json").string()));
  write_text(d / "junk.json", "{\"state\": 3, \"key\": [1]}");
  EXPECT_FALSE(read_batch_job_status((d / "junk.json").string()));
  write_text(d / "half.json", "{\"state\": \"done\", \"ke");
  EXPECT_FALSE(read_batch_job_status((d / "half.json").string()));

  BatchJob a, b;
  a.id = "t1";
  a.input = "/data/t1.las";
  b.id = "t2";
  b.input = "/data/t,2.las";
  const BatchSummaryCounts counts = write_batch_summary((d / "summary.csv").string(), d.string(), {a, b});
  EXPECT_EQ(counts.done, 1u);
  EXPECT_EQ(counts.not_done, 0u);
  EXPECT_EQ(counts.missing, 1u);
  std::ifstream in(d / "summary.csv");
  std::string header, row1, row2;
  std::getline(in, header);
  std::getline(in, row1);
  std::getline(in, row2);
  EXPECT_EQ(header.rfind("id,kind,input,state,exit_code,seconds,cpu_seconds,peak_rss_mb,mesh,tree_height_m,dbh_m,total_volume_m3", 0), 0u);
  EXPECT_EQ(row1.rfind("t1,scan,/data/t1.las,done,0,1.250,2.500,30.0,t1/t1.glb,12,0.3,0.5,", 0), 0u) << row1;
  EXPECT_EQ(row2.rfind("t2,scan,\"/data/t,2.las\",missing,", 0), 0u) << row2;
}

}  // namespace
}  // namespace treerecon
