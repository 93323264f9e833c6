#pragma once
// Progress on stderr for long steps: a line that updates in place on a terminal, plain lines
// (at most one per 10 %) when stderr is a file or pipe, nothing when quiet. For embedders: a
// listener sees every step and warning, Output::None prints nothing, cancel() stops the work.
#include <atomic>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <mutex>
#include <string>
#include <vector>

namespace treerecon {

class Progress {
 public:
  // All: progress and warnings on stderr (the CLI); Warnings: warnings only (the CLI's --quiet);
  // None: nothing on stderr (a library caller: read warnings() or set a warning listener).
  enum class Output : std::uint8_t { All, Warnings, None };
  explicit Progress(bool quiet = false);
  explicit Progress(Output output);
  // A shared instance that prints nothing, for library callers that do not want output. Its
  // warnings are dropped (not kept by warnings()); cancel() on it is ignored.
  static Progress& silent();

  bool quiet() const noexcept { return quiet_; }
  // Starts a named step: "mesh: building tubes".
  void begin(const std::string& step, std::size_t total = 0);
  // Thread-safe; cheap when nothing needs printing.
  void update(std::size_t done);
  void end();
  // A one-off information line; silenced by quiet.
  void message(const std::string& line);
  // "warning: <line>" on stderr unless Output::None (warnings are not progress, so --quiet
  // keeps them); kept for warnings() and passed to the warning listener in every mode.
  void warn(const std::string& line);
  // Every warning so far, in order (none for silent()).
  std::vector<std::string> warnings() const;

  // Cooperative cancellation, from any thread: the next begin() or update() of the running work
  // throws Cancelled (what(): "<step>: cancelled"). A cancelled call leaves no output behind
  // (outputs are written whole or not at all).
  void cancel() noexcept;
  bool cancelled() const noexcept { return cancelled_.load(std::memory_order_relaxed); }

  // An observer for a user interface that polls progress (`treerecon view`): called on begin
  // (done 0), update and end (done == total), also when quiet. Set it before the work starts;
  // it runs under the progress lock, so it must be cheap and must not call back into Progress.
  using Listener = std::function<void(const std::string& step, std::size_t done, std::size_t total)>;
  void set_listener(Listener listener);
  // Called with each warning's text (without "warning: "), also when nothing is printed. Same
  // rules as the listener.
  using WarningListener = std::function<void(const std::string& warning)>;
  void set_warning_listener(WarningListener listener);

 private:
  void throw_if_cancelled() const;  // with mutex_ held

  bool quiet_;
  bool print_warnings_;
  bool keep_warnings_ = true;
  bool tty_;
  std::atomic<bool> cancelled_{false};
  mutable std::mutex mutex_;
  std::vector<std::string> warnings_;
  WarningListener warning_listener_;
  std::string step_;
  std::size_t total_ = 0;
  int last_decile_ = -1;
  std::chrono::steady_clock::time_point last_draw_{};
  std::chrono::steady_clock::time_point start_{};
  Listener listener_;
};

}  // namespace treerecon
