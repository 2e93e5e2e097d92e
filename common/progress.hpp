#pragma once
// Progress on stderr for long work: one status line, redrawn in place on a
// terminal, and written as a new line into a log (no terminal) only when it
// has news, so CI logs stay short.

#include <chrono>
#include <cstdint>
#include <string>

namespace intentloop {

/// The one status line under Progress and the sweep's line.
class StatusLine {
 public:
  /// On a terminal, redraws at most every `tty_interval`.
  StatusLine(bool enabled, std::chrono::milliseconds tty_interval);
  bool tty() const { return tty_; }
  /// Draws `text`: on a terminal if the interval has passed, into a log if
  /// `news` differs from the last line's. `final` always draws and ends the line.
  void show(const std::string& text, std::uint64_t news, bool final = false);

 private:
  bool enabled_, tty_;
  std::chrono::milliseconds interval_;
  std::chrono::steady_clock::time_point last_draw_{};
  std::uint64_t last_news_ = ~std::uint64_t{0};
};

/// A progress bar for work of a known size: on a terminal a bar with the time
/// left, into a log a line per 10 %.
class Progress {
 public:
  Progress(std::string label, double total, bool enabled = true);
  /// `done` of `total`, with a short note (e.g. the sample count).
  void update(double done, const std::string& note = {});
  void finish(const std::string& note = {});

 private:
  std::string text(double done, const std::string& note, bool final) const;
  std::string label_;
  double total_;
  StatusLine line_;
  std::chrono::steady_clock::time_point start_;
};

}  // namespace intentloop
