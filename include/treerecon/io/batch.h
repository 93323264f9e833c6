#pragma once
// Batches of trees (docs/batch.md): the manifest that lists the jobs, the key that says whether a
// job must run again, the status file each finished job leaves, and the summary of all trees.
// Running the jobs is the CLI's part (`treerecon batch`: one process per job).
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace treerecon {

enum class BatchJobKind : std::uint8_t { Scan, Photo, Mask };

// "scan", "photo", "mask".
const char* batch_job_kind_name(BatchJobKind kind);

// One tree to make: the input and its per-line options.
struct BatchJob {
  std::string id;     // output folder name under the batch's output folder; unique
  std::string input;  // path as usable from the current directory
  BatchJobKind kind = BatchJobKind::Scan;
  std::optional<std::string> species;  // photo and mask only
  std::optional<std::string> season;   // every kind
  std::optional<double> height;        // photo and mask only (metres)
  std::optional<std::uint64_t> seed;
  std::vector<std::string> options;  // further flags for the command, split on blanks
  std::size_t line = 0;              // 1-based line in the manifest, for messages
};

struct BatchManifest {
  std::string source;  // the manifest file, or the plot.csv of a segment folder
  std::vector<BatchJob> jobs;
};

// Reads a CSV manifest, or the output folder of `treerecon segment` (its plot.csv: one scan job
// per tree). CSV: comma-separated, double quotes around fields that hold commas or quotes ("" for
// a quote), blank lines and lines starting with '#' skipped. The first line is a header when its
// first field is `input`; its columns, in any order: input (required), id, kind, species, season,
// height, seed, options. Without a header the columns are input, kind, species, height, seed,
// options. Relative inputs are relative to the manifest's folder. Throws InputError naming the
// manifest and line for an unknown column, kind or option, a missing input file, a duplicate id,
// or an option the batch sets itself.
BatchManifest read_batch_manifest(const std::string& path);

// The jobs of shard `index` of `count` (every count-th job from the index-th): array tasks of a
// cluster each take one shard. Throws InputError unless index < count.
std::vector<BatchJob> batch_shard(const std::vector<BatchJob>& jobs, std::size_t index, std::size_t count);

// FNV-1a 64 (Fowler, Noll, Vo) of `text`, continuing from `seed`: short and deterministic, for
// deciding whether inputs changed, not for security.
std::uint64_t fnv1a64(const void* data, std::size_t size, std::uint64_t seed = 14695981039346656037ull);

// The job's key, 16 hex digits: FNV-1a of the version, the command's arguments and the input
// file's bytes. A job whose key is unchanged since it finished is not run again.
std::string batch_job_key(const std::string& version, const std::vector<std::string>& arguments,
                          const std::string& input_path);

// What a finished (or killed) job leaves in its folder as status.json.
struct BatchJobStatus {
  std::string id, input, kind, key, version;
  // "done"; "failed": exit code 1 or 2 (bad input, internal error; the log says why), not run again
  // for the same key; "killed" (a signal) or "crashed" (another exit code): run again.
  std::string state;
  int exit_code = 0;
  int signal = 0;
  double seconds = 0;       // wall
  double cpu_seconds = 0;   // user + system
  double peak_rss_mb = 0;
  std::string error;                 // the job's last "error: ..." line, if any
  std::vector<std::string> outputs;  // files the job made, relative to its folder
};

// Written whole or not at all (temporary file + rename).
void write_batch_job_status(const std::string& path, const BatchJobStatus& status);
// std::nullopt when the file is absent, unreadable or not a status (a job that never finished).
std::optional<BatchJobStatus> read_batch_job_status(const std::string& path);

// The summary of a batch, one row per job in manifest order: id, kind, input, state, exit code,
// seconds, CPU seconds, peak memory, the mesh, and for scans the tree figures of its
// NAME_tree.csv (volumes, height, DBH, crown), then the error. A job without a status (never
// finished) has state "missing". `root` is the batch's output folder. Returns the counts by state.
struct BatchSummaryCounts {
  std::size_t done = 0;
  std::size_t not_done = 0;  // failed, killed or crashed
  std::size_t missing = 0;   // no status: never finished
};
BatchSummaryCounts write_batch_summary(const std::string& path, const std::string& root, const std::vector<BatchJob>& jobs);

}  // namespace treerecon
