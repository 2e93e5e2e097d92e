#pragma once
// A progress bar on stderr for long work: redrawn in place on a terminal, a line
// per 10 % otherwise (logs, CI).

#include <chrono>
#include <string>

namespace intentloop {

class Progress {
 public:
  Progress(std::string label, double total, bool enabled = true);
  /// `done` of `total`, with a short note (e.g. the sample count).
  void update(double done, const std::string& note = {});
  void finish(const std::string& note = {});

 private:
  void draw(double done, const std::string& note, bool final);
  std::string label_;
  double total_;
  bool enabled_, tty_;
  int last_decile_ = -1;
  std::chrono::steady_clock::time_point start_, last_draw_;
};

}  // namespace intentloop
