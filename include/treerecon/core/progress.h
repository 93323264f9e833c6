#pragma once
// Progress on stderr for long steps: a line that updates in place on a terminal, plain lines
// (at most one per 10 %) when stderr is a file or pipe, nothing when quiet.
#include <chrono>
#include <cstddef>
#include <functional>
#include <mutex>
#include <string>

namespace treerecon {

class Progress {
 public:
  explicit Progress(bool quiet = false);
  // A silent instance for library callers that do not want output.
  static Progress& silent();

  bool quiet() const noexcept { return quiet_; }
  // Starts a named step: "mesh: building tubes".
  void begin(const std::string& step, std::size_t total = 0);
  // Thread-safe; cheap when nothing needs printing.
  void update(std::size_t done);
  void end();
  // A one-off information line; silenced by quiet.
  void message(const std::string& line);
  // "warning: <line>", printed even when quiet (warnings are not progress).
  void warn(const std::string& line);

  // An observer for a user interface that polls progress (`treerecon view`): called on begin
  // (done 0), update and end (done == total), also when quiet. Set it before the work starts;
  // it runs under the progress lock, so it must be cheap and must not call back into Progress.
  using Listener = std::function<void(const std::string& step, std::size_t done, std::size_t total)>;
  void set_listener(Listener listener);

 private:
  bool quiet_;
  bool tty_;
  std::mutex mutex_;
  std::string step_;
  std::size_t total_ = 0;
  int last_decile_ = -1;
  std::chrono::steady_clock::time_point last_draw_{};
  std::chrono::steady_clock::time_point start_{};
  Listener listener_;
};

}  // namespace treerecon
