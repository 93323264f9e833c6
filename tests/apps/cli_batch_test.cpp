// `treerecon batch` end to end: outputs equal to the single command, skipping of finished jobs,
// failures in the summary, shards and merge, and a batch killed with SIGKILL that resumes.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <thread>

#include "test_util.h"

namespace treerecon {
namespace {

namespace fs = std::filesystem;
using test::run_cli;
using test::slurp;

// A small stem: a vertical cylinder of `radius` with a ring of points every 2 cm, 1.2 m tall.
void write_stem(const fs::path& p, double radius) {
  std::ofstream out(p);
  constexpr int kRings = 60, kPerRing = 24;
  for (int k = 0; k < kRings; ++k) {
    for (int i = 0; i < kPerRing; ++i) {
      const double a = 2 * M_PI * (i + 0.5 * (k % 2)) / kPerRing;
      out << radius * std::cos(a) << ' ' << radius * std::sin(a) << ' ' << 0.02 * k << '\n';
    }
  }
}

std::vector<std::string> lines_of(const fs::path& p) {
  std::vector<std::string> out;
  std::ifstream in(p);
  for (std::string l; std::getline(in, l);) out.push_back(l);
  return out;
}

// The summary row of job `id`.
std::string row(const fs::path& summary, const std::string& id) {
  for (const std::string& l : lines_of(summary)) {
    if (l.rfind(id + ",", 0) == 0) return l;
  }
  return "";
}

struct Fixture {
  fs::path dir, manifest;
};

// Jobs a, b, c: three stems; `bad`: an empty cloud (fails with exit 1) when `with_bad`.
Fixture make_batch(bool with_bad) {
  Fixture f;
  f.dir = test::temp_dir();
  write_stem(f.dir / "a.xyz", 0.10);
  write_stem(f.dir / "b.xyz", 0.08);
  write_stem(f.dir / "c.xyz", 0.12);
  std::ofstream(f.dir / "empty.xyz") << "# nothing here\n";
  f.manifest = f.dir / "m.csv";
  std::ofstream m(f.manifest);
  m << "input,id,seed\na.xyz,,\nb.xyz,,2\nc.xyz,,\n";
  if (with_bad) m << "empty.xyz,bad,\n";
  return f;
}

TEST(BatchCli, SameTreesAsTheSingleCommandSkipsFinishedJobsAndReportsFailures) {
  const Fixture f = make_batch(true);
  const fs::path out = f.dir / "out";
  const std::string cmd = "batch " + f.manifest.string() + " -o " + out.string() + " --jobs 2";
  auto r = run_cli(cmd + " --report " + (f.dir / "r.json").string());
  EXPECT_EQ(r.exit_code, 1) << r.err;
  EXPECT_NE(r.err.find("error: " + f.manifest.string() + ": 1 of 4 jobs failed"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("bad: failed: "), std::string::npos) << r.err;
  EXPECT_NE(r.out.find("4 ran (3 done, 1 failed, 0 killed), 0 up to date"), std::string::npos) << r.out;
  for (const std::string id : {"a", "b", "c"}) {
    for (const std::string& file : std::vector<std::string>{id + ".glb", id + ".csv", id + "_tree.csv", "report.json", "log.txt", "status.json"}) {
      EXPECT_TRUE(fs::is_regular_file(out / id / file)) << id << "/" << file;
    }
    EXPECT_EQ(row(out / "summary.csv", id).rfind(id + ",scan," + (f.dir / (id + ".xyz")).string() + ",done,0,", 0), 0u)
        << row(out / "summary.csv", id);
  }
  const std::string bad = row(out / "summary.csv", "bad");
  EXPECT_NE(bad.find(",failed,1,"), std::string::npos) << bad;
  EXPECT_NE(bad.find("no points"), std::string::npos) << bad;
  EXPECT_FALSE(fs::exists(out / "bad" / "bad.glb"));
  EXPECT_EQ(lines_of(out / "summary.csv").size(), 5u);

  // A batch tree is the single command's tree, byte for byte (seed 2 for b, from its line).
  const fs::path single = f.dir / "single";
  fs::create_directories(single);
  r = run_cli("cloud " + (f.dir / "b.xyz").string() + " -o " + (single / "b.glb").string() + " --qsm " +
              (single / "b.csv").string() + " --seed 2 --quiet");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(slurp(single / "b.glb"), slurp(out / "b" / "b.glb"));
  EXPECT_EQ(slurp(single / "b.csv"), slurp(out / "b" / "b.csv"));

  // Again: nothing runs (the failed job's input is unchanged), outputs untouched.
  const auto stamp = fs::last_write_time(out / "a" / "a.glb");
  r = run_cli(cmd);
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.out.find("0 ran (0 done, 0 failed, 0 killed), 4 up to date"), std::string::npos) << r.out;
  EXPECT_EQ(fs::last_write_time(out / "a" / "a.glb"), stamp);
  // A changed input and a lost output run again; nothing else does.
  write_stem(f.dir / "c.xyz", 0.11);
  fs::remove(out / "b" / "b.glb");
  r = run_cli(cmd + " --quiet");
  EXPECT_EQ(r.exit_code, 1);
  r = run_cli(cmd + " --merge");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.out.find("4 jobs, 3 done, 1 failed, 0 not run yet"), std::string::npos) << r.out;
  EXPECT_TRUE(fs::is_regular_file(out / "b" / "b.glb"));
  EXPECT_EQ(fs::last_write_time(out / "a" / "a.glb"), stamp);
  EXPECT_EQ(slurp(single / "b.glb"), slurp(out / "b" / "b.glb"));
}

TEST(BatchCli, ShardsThenMergeCoverEveryJob) {
  const Fixture f = make_batch(false);
  const fs::path out = f.dir / "out";
  const std::string cmd = "batch " + f.manifest.string() + " -o " + out.string();
  auto r = run_cli(cmd + " --shard 1/2 --quiet");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_TRUE(fs::exists(out / "b" / "b.glb"));
  EXPECT_FALSE(fs::exists(out / "a"));
  EXPECT_FALSE(fs::exists(out / "c"));
  EXPECT_EQ(lines_of(out / "summary-1-of-2.csv").size(), 2u);
  r = run_cli(cmd + " --merge");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("0 jobs failed and 2 have not run"), std::string::npos) << r.err;
  EXPECT_NE(row(out / "summary.csv", "a").find(",missing,"), std::string::npos);
  r = run_cli(cmd + " --shard 0/2");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("2 jobs: 2 ran (2 done"), std::string::npos) << r.out;
  r = run_cli(cmd + " --merge");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  for (const std::string id : {"a", "b", "c"}) EXPECT_NE(row(out / "summary.csv", id).find(",done,0,"), std::string::npos);
  r = run_cli(cmd + " --shard 2/2");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("error: --shard: 2/2"), std::string::npos) << r.err;
  r = run_cli(cmd + " --shard two");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("is not I/N"), std::string::npos) << r.err;
}

// `exe batch MANIFEST -o OUT --jobs 1` in the background (output to LOG), returned once its first
// job (a) has finished, or after two minutes.
pid_t start_batch_until_first_job(const fs::path& exe, const Fixture& f, const fs::path& out, const fs::path& log) {
  const pid_t pid = ::fork();
  if (pid == 0) {
    const std::string e = exe.string(), m = f.manifest.string(), o = out.string(), l = log.string();
    std::freopen(l.c_str(), "w", stderr);
    std::freopen(l.c_str(), "a", stdout);
    ::execl(e.c_str(), e.c_str(), "batch", m.c_str(), "-o", o.c_str(), "--jobs", "1", static_cast<char*>(nullptr));
    ::_exit(127);
  }
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(120);
  while (pid > 0 && !fs::exists(out / "a" / "status.json") && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return pid;
}

TEST(BatchCli, KilledBatchResumesAndRedoesOnlyUnfinishedJobs) {
  const Fixture f = make_batch(false);
  const fs::path out = f.dir / "out";
  // Kill the batch (SIGKILL: no clean-up) as soon as its first job has finished.
  const pid_t pid = start_batch_until_first_job(TREERECON_CLI, f, out, f.dir / "killed.log");
  ASSERT_GE(pid, 0);
  ::kill(pid, SIGKILL);
  int status = 0;
  ::waitpid(pid, &status, 0);
  ASSERT_TRUE(fs::exists(out / "a" / "status.json"));
  EXPECT_FALSE(fs::exists(out / "summary.csv"));
  // The job that was running died with the batch: no status, and no half-written mesh.
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  EXPECT_FALSE(fs::exists(out / "b" / "status.json"));
  const auto r = run_cli("batch " + f.manifest.string() + " -o " + out.string() + " --jobs 2");
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("3 jobs: 2 ran (2 done, 0 failed, 0 killed), 1 up to date"), std::string::npos) << r.out;
  // Nothing half-written is left: temporary files of the killed job are gone.
  for (const auto& e : fs::recursive_directory_iterator(out)) {
    EXPECT_EQ(e.path().filename().string().find(".tmp-"), std::string::npos) << e.path();
  }
  for (const std::string id : {"a", "b", "c"}) EXPECT_NE(row(out / "summary.csv", id).find(",done,0,"), std::string::npos);
}

// treerecon rebuilt or upgraded while a batch runs (the file replaced, as a linker or a package
// manager does): the jobs still start, with the executable the batch started with.
TEST(BatchCli, ExecutableReplacedDuringTheBatch) {
  const Fixture f = make_batch(false);
  const fs::path out = f.dir / "out", bin = f.dir / "bin";
  fs::create_directories(bin);
  const fs::path cli = fs::path(TREERECON_CLI);
  fs::copy_file(cli, bin / "treerecon");
  fs::copy_file(cli.parent_path() / "treerecon-full", bin / "treerecon-full");
  const pid_t pid = start_batch_until_first_job(bin / "treerecon", f, out, f.dir / "batch.log");
  ASSERT_GE(pid, 0);
  fs::remove(bin / "treerecon");
  fs::copy_file(cli, bin / "treerecon");
  int status = 0;
  ::waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 0) << slurp(f.dir / "batch.log");
  for (const std::string id : {"a", "b", "c"}) EXPECT_NE(row(out / "summary.csv", id).find(",done,0,"), std::string::npos) << id;
}

TEST(BatchCli, BadManifestIsOneClearError) {
  const fs::path d = test::temp_dir();
  write_stem(d / "a.xyz", 0.1);
  std::ofstream(d / "m.csv") << "input,colour\na.xyz,red\n";
  auto r = run_cli("batch " + (d / "m.csv").string() + " -o " + (d / "out").string());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("error: " + (d / "m.csv").string() + ": line 1: unknown column 'colour'"), std::string::npos) << r.err;
  r = run_cli("batch " + (d / "absent.csv").string() + " -o " + (d / "out").string());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("cannot open the manifest"), std::string::npos) << r.err;
  std::ofstream(d / "file") << "x";
  std::ofstream(d / "m2.csv") << "a.xyz\n";
  r = run_cli("batch " + (d / "m2.csv").string() + " -o " + (d / "file").string());
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("exists and is not a folder"), std::string::npos) << r.err;
}

}  // namespace
}  // namespace treerecon
