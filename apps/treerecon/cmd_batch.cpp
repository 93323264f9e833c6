// treerecon batch MANIFEST -o OUT: many trees, one process per job (docs/batch.md).
// Each job runs this same executable with the single command (`cloud` or `image`), so a batch
// tree is byte for byte the tree of the single command; a crashing job cannot take the batch down.
#include <fcntl.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <thread>

#include "command.h"
#include "treerecon/core/error.h"
#include "treerecon/io/batch.h"

namespace treerecon::cli {
namespace {

namespace fs = std::filesystem;

struct BatchArgs {
  std::string manifest, output, shard = "0/1", format = "glb";
  unsigned jobs = 1;
  std::uint64_t seed = 1;
  bool retry_failed = false, merge = false;
};

// Stands for the input path in the arguments the key is made of: moving the input (or the batch
// folder) does not make a job run again, changing its bytes does.
constexpr const char* kInputPlaceholder = "{input}";

struct PlannedJob {
  BatchJob job;
  std::vector<std::string> args;     // with kInputPlaceholder
  std::vector<std::string> outputs;  // relative to the job's folder; the mesh first
  std::string key;
};

PlannedJob plan(const BatchJob& job, const BatchArgs& a) {
  PlannedJob p;
  p.job = job;
  const std::string mesh = job.id + "." + a.format;
  const std::string seed = std::to_string(job.seed.value_or(a.seed));
  if (job.kind == BatchJobKind::Scan) {
    const std::string qsm = job.id + ".csv";  // and NAME_tree.csv beside it
    p.args = {"cloud", kInputPlaceholder, "-o", mesh, "--qsm", qsm, "--seed", seed};
    p.outputs = {mesh, qsm, job.id + "_tree.csv"};
  } else {
    p.args = {"image", kInputPlaceholder, "-o", mesh, "--seed", seed};
    if (job.kind == BatchJobKind::Mask) p.args.push_back("--mask");
    if (job.species) p.args.insert(p.args.end(), {"--species", *job.species});
    if (job.height) {
      char h[32];
      std::snprintf(h, sizeof h, "%.6g", *job.height);
      p.args.insert(p.args.end(), {"--height", h});
    }
    p.outputs = {mesh};
  }
  if (job.season) p.args.insert(p.args.end(), {"--season", *job.season});
  p.args.insert(p.args.end(), job.options.begin(), job.options.end());
  p.args.insert(p.args.end(), {"--report", "report.json"});
  p.outputs.push_back("report.json");
  return p;
}

// The executable's identity: its version and the bytes of the binaries a job runs, so that a
// rebuilt treerecon reruns the jobs (the version number alone does not change between commits).
std::string engine_identity(const fs::path& self) {
  std::string id = std::string("treerecon ") + TREERECON_VERSION;
  id += " " + self.filename().string() + ":" + batch_job_key("", {}, "/proc/self/exe");
  const fs::path full = self.parent_path() / "treerecon-full";
  std::error_code ec;
  if (full != self && fs::is_regular_file(full, ec)) id += " treerecon-full:" + batch_job_key("", {}, full.string());
  return id;
}

// This process's own peak resident memory (VmHWM), MB: the batch's cost beside its jobs'.
double own_peak_rss_mb() {
  std::ifstream in("/proc/self/status");
  for (std::string line; std::getline(in, line);) {
    if (line.rfind("VmHWM:", 0) == 0) return std::stod(line.substr(6)) / 1024.0;  // kB
  }
  return 0;
}

std::string last_error_line(const fs::path& log) {
  std::ifstream in(log);
  std::string line, last;
  while (std::getline(in, line)) {
    if (line.rfind("error: ", 0) == 0) last = line.substr(7);
  }
  return last;
}

// fork + exec of `self` in the job's folder, stdout and stderr to log.txt. The child dies with
// the batch (PR_SET_PDEATHSIG), so a killed batch leaves no orphan writing into its folder.
pid_t start_job(const fs::path& self, const fs::path& dir, const std::vector<std::string>& args) {
  std::vector<std::string> argv_store;
  argv_store.push_back(self.string());
  argv_store.insert(argv_store.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (auto& s : argv_store) argv.push_back(s.data());
  argv.push_back(nullptr);
  const std::string dir_s = dir.string();
  const std::string log_s = (dir / "log.txt").string();
  const pid_t parent = ::getpid();
  std::fflush(nullptr);
  const pid_t pid = ::fork();
  if (pid < 0) throw IoError(dir_s, std::string("cannot start the job: ") + std::strerror(errno));
  if (pid == 0) {
    ::prctl(PR_SET_PDEATHSIG, SIGKILL);
    if (::getppid() != parent) ::_exit(127);
    if (::chdir(dir_s.c_str()) != 0) ::_exit(127);
    const int log = ::open(log_s.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    const int null = ::open("/dev/null", O_RDONLY | O_CLOEXEC);
    if (log < 0 || null < 0) ::_exit(127);
    ::dup2(null, 0);
    ::dup2(log, 1);
    ::dup2(log, 2);
    // /proc/self/exe, not its path: a treerecon rebuilt or upgraded while a batch runs replaces
    // the file, and every later job would fail to start (the path reads "... (deleted)") or run
    // another version than the one the jobs' keys name.
    ::execv("/proc/self/exe", argv.data());
    const char* msg = "error: cannot run treerecon for this job\n";
    (void)!::write(2, msg, std::strlen(msg));
    ::_exit(127);
  }
  return pid;
}

void run_batch(const BatchArgs& a, Context& ctx) {
  std::size_t shard_index = 0, shard_count = 1;
  {
    const std::size_t slash = a.shard.find('/');
    try {
      if (slash == std::string::npos) throw std::invalid_argument("no /");
      std::size_t used = 0;
      shard_index = std::stoul(a.shard.substr(0, slash), &used);
      if (used != slash) throw std::invalid_argument("trailing");
      shard_count = std::stoul(a.shard.substr(slash + 1), &used);
      if (used != a.shard.size() - slash - 1) throw std::invalid_argument("trailing");
    } catch (const std::exception&) {
      throw InputError("--shard", "'" + a.shard + "' is not I/N (for example 0/4; on Slurm, $SLURM_ARRAY_TASK_ID/N)");
    }
  }
  BatchManifest manifest;
  {
    auto s = ctx.report.stage("read");
    manifest = read_batch_manifest(a.manifest);
  }
  std::error_code ec;
  const fs::path out = fs::absolute(a.output, ec);
  if (fs::exists(out, ec) && !fs::is_directory(out, ec)) throw InputError(a.output, "exists and is not a folder");
  fs::create_directories(out, ec);
  if (ec) throw IoError(a.output, "cannot create the folder: " + ec.message());

  if (a.merge) {
    auto s = ctx.report.stage("summary");
    const std::string summary = (out / "summary.csv").string();
    const BatchSummaryCounts c = write_batch_summary(summary, out.string(), manifest.jobs);
    const std::size_t missing = c.missing, failed = c.not_done;
    ctx.report.set("jobs/total", manifest.jobs.size());
    ctx.report.set("jobs/missing", missing);
    ctx.report.set("jobs/failed", failed);
    if (!ctx.global.quiet) {
      std::printf("batch: %zu jobs, %zu done, %zu failed, %zu not run yet -> %s\n", manifest.jobs.size(),
                  manifest.jobs.size() - missing - failed, failed, missing, summary.c_str());
    }
    if (missing + failed > 0) {
      throw InputError(a.manifest, std::to_string(failed) + " jobs failed and " + std::to_string(missing) +
                                       " have not run (see " + summary + "; run the batch or its shards again)");
    }
    return;
  }

  const std::vector<BatchJob> jobs = batch_shard(manifest.jobs, shard_index, shard_count);
  const fs::path self = fs::read_symlink("/proc/self/exe", ec);
  if (ec) throw IoError("/proc/self/exe", ec.message());
  std::vector<PlannedJob> pending;
  std::size_t skipped = 0;
  std::string engine;
  {
    auto s = ctx.report.stage("plan");
    engine = engine_identity(self);
    for (const BatchJob& job : jobs) {
      PlannedJob p = plan(job, a);
      p.key = batch_job_key(engine, p.args, job.input);
      const fs::path dir = out / job.id;
      const auto st = read_batch_job_status((dir / "status.json").string());
      bool current = st && st->key == p.key && st->version == engine;
      if (current && st->state == "done") {
        for (const std::string& o : p.outputs) current = current && fs::is_regular_file(dir / o, ec);
      } else if (current) {
        current = st->state == "failed" && !a.retry_failed;  // the same input fails the same way
      }
      if (current) {
        ++skipped;
        continue;
      }
      pending.push_back(std::move(p));
    }
  }

  const unsigned workers = a.jobs == 0 ? std::max(1u, std::thread::hardware_concurrency()) : a.jobs;
  std::size_t done = 0, failed = 0, killed = 0, started = 0;
  double seconds_sum = 0, cpu_sum = 0, rss_max = 0;
  {
    auto s = ctx.report.stage("run");
    struct Running {
      std::size_t index;
      std::chrono::steady_clock::time_point start;
    };
    std::map<pid_t, Running> running;
    ctx.progress.begin("batch: " + std::to_string(pending.size()) + " jobs (" + std::to_string(skipped) + " up to date)", pending.size());
    std::size_t finished = 0;
    while (finished < pending.size()) {
      while (running.size() < workers && started < pending.size()) {
        PlannedJob& p = pending[started];
        const fs::path dir = out / p.job.id;
        fs::create_directories(dir, ec);
        if (ec) throw IoError(dir.string(), "cannot create the folder: " + ec.message());
        fs::remove(dir / "status.json", ec);  // running now: no longer finished
        // Temporary files of a run that was killed while writing (write_file_atomically's
        // ".NAME.tmp-PID"): the folder is this job's alone.
        for (const auto& e : fs::directory_iterator(dir, ec)) {
          const std::string name = e.path().filename().string();
          if (name.size() > 1 && name[0] == '.' && name.find(".tmp-") != std::string::npos) fs::remove(e.path(), ec);
        }
        std::vector<std::string> args = p.args;
        for (std::string& arg : args) {
          if (arg == kInputPlaceholder) arg = fs::absolute(p.job.input).string();
        }
        running[start_job(self, dir, args)] = {started, std::chrono::steady_clock::now()};
        ++started;
      }
      int wstatus = 0;
      rusage usage{};
      const pid_t pid = ::wait4(-1, &wstatus, 0, &usage);
      if (pid < 0) {
        if (errno == EINTR) continue;
        throw InternalError("batch", std::string("wait4: ") + std::strerror(errno));
      }
      const auto it = running.find(pid);
      if (it == running.end()) continue;
      const PlannedJob& p = pending[it->second.index];
      const fs::path dir = out / p.job.id;
      BatchJobStatus st;
      st.id = p.job.id;
      st.input = p.job.input;
      st.kind = batch_job_kind_name(p.job.kind);
      st.key = p.key;
      st.version = engine;
      st.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - it->second.start).count();
      st.cpu_seconds = static_cast<double>(usage.ru_utime.tv_sec + usage.ru_stime.tv_sec) +
                       1e-6 * static_cast<double>(usage.ru_utime.tv_usec + usage.ru_stime.tv_usec);
      st.peak_rss_mb = static_cast<double>(usage.ru_maxrss) / 1024.0;  // kB on Linux
      running.erase(it);
      if (WIFSIGNALED(wstatus)) {
        st.state = "killed";
        st.signal = WTERMSIG(wstatus);
        st.exit_code = 128 + st.signal;
        st.error = std::string("killed by signal ") + std::to_string(st.signal) + " (" + strsignal(st.signal) + ")";
      } else {
        st.exit_code = WEXITSTATUS(wstatus);
        // 1 and 2 are treerecon's own verdicts (bad input, internal error): the same input fails
        // the same way. Anything else (127: could not start) is run again next time.
        st.state = st.exit_code == 0 ? "done" : st.exit_code == 1 || st.exit_code == 2 ? "failed" : "crashed";
        if (st.exit_code != 0) {
          st.error = last_error_line(dir / "log.txt");
          if (st.error.empty()) st.error = "exit code " + std::to_string(st.exit_code);
        }
      }
      if (st.state == "done") {
        for (const std::string& o : p.outputs) {
          if (!fs::is_regular_file(dir / o, ec)) {
            st.state = "failed";
            st.exit_code = 2;
            st.error = o + " was not written (internal error; please report it)";
          }
        }
      }
      if (st.state == "done") st.outputs = p.outputs;
      write_batch_job_status((dir / "status.json").string(), st);
      seconds_sum += st.seconds;
      cpu_sum += st.cpu_seconds;
      rss_max = std::max(rss_max, st.peak_rss_mb);
      if (st.state == "done") ++done;
      else if (st.state == "killed" || st.state == "crashed") ++killed;
      else ++failed;
      if (st.state != "done") ctx.progress.warn(p.job.id + ": " + st.state + ": " + st.error + " (" + (dir / "log.txt").string() + ")");
      ctx.progress.update(++finished);
    }
    ctx.progress.end();
  }

  const std::string summary =
      (out / (shard_count == 1 ? std::string("summary.csv")
                               : "summary-" + std::to_string(shard_index) + "-of-" + std::to_string(shard_count) + ".csv"))
          .string();
  std::size_t not_done = 0;
  {
    auto s = ctx.report.stage("summary");
    const BatchSummaryCounts c = write_batch_summary(summary, out.string(), jobs);
    not_done = c.not_done + c.missing;
  }
  const std::size_t ran = done + failed + killed;
  ctx.report.set("jobs/total", manifest.jobs.size());
  ctx.report.set("jobs/shard", jobs.size());
  ctx.report.set("jobs/skipped", skipped);
  ctx.report.set("jobs/ran", ran);
  ctx.report.set("jobs/done", done);
  ctx.report.set("jobs/failed", failed);
  ctx.report.set("jobs/killed", killed);
  ctx.report.set("jobs/workers", workers);
  ctx.report.set("seconds_per_job_mean", ran ? seconds_sum / static_cast<double>(ran) : 0.0);
  ctx.report.set("cpu_seconds_per_job_mean", ran ? cpu_sum / static_cast<double>(ran) : 0.0);
  ctx.report.set("peak_rss_mb_max", rss_max);
  ctx.report.set("batch_peak_rss_mb", own_peak_rss_mb());
  if (!ctx.global.quiet) {
    std::printf("batch: %zu jobs: %zu ran (%zu done, %zu failed, %zu killed), %zu up to date -> %s\n", jobs.size(), ran, done,
                failed, killed, skipped, summary.c_str());
  }
  if (not_done > 0) {
    throw InputError(a.manifest, std::to_string(not_done) + " of " + std::to_string(jobs.size()) +
                                     " jobs failed or did not finish (see " + summary + " and each job's log.txt)");
  }
}

const bool registered = register_command(
    "batch", "Make many trees from a CSV manifest or a segment folder, resumable, in shards (docs/batch.md)",
    [](CLI::App& sub) -> CommandBody {
      auto a = std::make_shared<BatchArgs>();
      sub.add_option("MANIFEST", a->manifest, "CSV manifest (input[,kind,species,height,seed,options]) or a treerecon segment folder")
          ->required();
      sub.add_option("-o,--output", a->output, "Output folder: one folder per job (mesh, tables, report.json, log.txt, status.json)")
          ->required();
      sub.add_option("-j,--jobs", a->jobs, "Jobs run at once on this machine (0: one per core)")->default_val(1);
      sub.add_option("--shard", a->shard, "Run only shard I of N (every N-th job from the I-th), 0 <= I < N: array tasks")
          ->default_val("0/1");
      sub.add_option("--format", a->format, "Mesh format of every job: glb or obj")
          ->check(CLI::IsMember({"glb", "obj"}))
          ->default_val("glb");
      sub.add_option("--seed", a->seed, "Seed of the jobs without a seed column")->default_val(1);
      sub.add_flag("--retry-failed", a->retry_failed, "Run failed jobs again even if their input is unchanged");
      sub.add_flag("--merge", a->merge, "Run nothing: gather every job's status into OUT/summary.csv (after the shards)");
      return [a](Context& ctx) { run_batch(*a, ctx); };
    });

}  // namespace
}  // namespace treerecon::cli
