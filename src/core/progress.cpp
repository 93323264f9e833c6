#include "treerecon/core/progress.h"

#include <unistd.h>

#include <cstdio>

#include "treerecon/core/error.h"

namespace treerecon {

Progress::Progress(bool quiet) : Progress(quiet ? Output::Warnings : Output::All) {}

Progress::Progress(Output output)
    : quiet_(output != Output::All),
      print_warnings_(output != Output::None),
      tty_(::isatty(STDERR_FILENO) == 1) {}

Progress& Progress::silent() {
  static Progress& p = [] () -> Progress& {
    static Progress q(Output::None);
    q.keep_warnings_ = false;  // shared by every caller: keeping them would only grow
    return q;
  }();
  return p;
}

void Progress::set_listener(Listener listener) {
  std::lock_guard lock(mutex_);
  listener_ = std::move(listener);
}

void Progress::set_warning_listener(WarningListener listener) {
  std::lock_guard lock(mutex_);
  warning_listener_ = std::move(listener);
}

void Progress::cancel() noexcept {
  if (this == &silent()) return;  // shared: one caller must not stop another's work
  cancelled_.store(true, std::memory_order_relaxed);
}

void Progress::throw_if_cancelled() const {
  if (cancelled()) throw Cancelled(step_.empty() ? "treerecon" : step_, "cancelled");
}

std::vector<std::string> Progress::warnings() const {
  std::lock_guard lock(mutex_);
  return warnings_;
}

void Progress::begin(const std::string& step, std::size_t total) {
  std::lock_guard lock(mutex_);
  step_ = step;
  throw_if_cancelled();
  if (listener_) listener_(step, 0, total);
  total_ = total;
  if (quiet_) return;
  last_decile_ = -1;
  start_ = std::chrono::steady_clock::now();
  if (tty_) {
    std::fprintf(stderr, "\r\033[K%s", step_.c_str());
  } else {
    std::fprintf(stderr, "%s\n", step_.c_str());
  }
  std::fflush(stderr);
}

void Progress::update(std::size_t done) {
  if (quiet_ && !listener_ && !cancelled()) return;  // unlocked read: set before work starts
  std::lock_guard lock(mutex_);
  throw_if_cancelled();
  if (listener_ && !step_.empty()) listener_(step_, done, total_);
  if (quiet_ || total_ == 0) return;
  const int decile = static_cast<int>(10.0 * static_cast<double>(done) / static_cast<double>(total_));
  const auto now = std::chrono::steady_clock::now();
  if (tty_) {
    if (now - last_draw_ < std::chrono::milliseconds(100)) return;
    last_draw_ = now;
    std::fprintf(stderr, "\r\033[K%s %3.0f%%", step_.c_str(),
                 100.0 * static_cast<double>(done) / static_cast<double>(total_));
  } else {
    if (decile <= last_decile_ || decile >= 10) return;
    last_decile_ = decile;
    std::fprintf(stderr, "%s %d%%\n", step_.c_str(), decile * 10);
  }
  std::fflush(stderr);
}

void Progress::end() {
  std::lock_guard lock(mutex_);
  if (listener_ && !step_.empty()) listener_(step_, total_, total_);
  if (quiet_) {
    total_ = 0;
    return;
  }
  const std::chrono::duration<double> d = std::chrono::steady_clock::now() - start_;
  if (tty_) {
    std::fprintf(stderr, "\r\033[K%s done (%.2f s)\n", step_.c_str(), d.count());
  } else {
    std::fprintf(stderr, "%s done (%.2f s)\n", step_.c_str(), d.count());
  }
  std::fflush(stderr);
  total_ = 0;
}

void Progress::message(const std::string& line) {
  if (quiet_) return;
  std::lock_guard lock(mutex_);
  std::fprintf(stderr, "%s%s\n", tty_ ? "\r\033[K" : "", line.c_str());
  std::fflush(stderr);
}

void Progress::warn(const std::string& line) {
  std::lock_guard lock(mutex_);
  if (keep_warnings_) warnings_.push_back(line);
  if (warning_listener_) warning_listener_(line);
  if (!print_warnings_) return;
  std::fprintf(stderr, "%swarning: %s\n", tty_ && !quiet_ ? "\r\033[K" : "", line.c_str());
  std::fflush(stderr);
}

}  // namespace treerecon
