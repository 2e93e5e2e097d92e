#include "sim/progress.hpp"

#include <unistd.h>

#include <algorithm>
#include <cstdio>

namespace intentloop {

Progress::Progress(std::string label, double total, bool enabled)
    : label_(std::move(label)), total_(std::max(total, 1e-9)), enabled_(enabled), tty_(::isatty(STDERR_FILENO) != 0),
      start_(std::chrono::steady_clock::now()), last_draw_(start_) {}

void Progress::update(double done, const std::string& note) {
  if (!enabled_) return;
  const auto now = std::chrono::steady_clock::now();
  if (tty_) {
    if (now - last_draw_ < std::chrono::milliseconds(100)) return;  // redraw at most 10 times a second
    last_draw_ = now;
    draw(done, note, false);
    return;
  }
  const int decile = static_cast<int>(10.0 * std::clamp(done / total_, 0.0, 1.0));
  if (decile == last_decile_) return;
  last_decile_ = decile;
  draw(done, note, false);
}

void Progress::finish(const std::string& note) {
  if (enabled_) draw(total_, note, true);
}

void Progress::draw(double done, const std::string& note, bool final) {
  const double fraction = std::clamp(done / total_, 0.0, 1.0);
  const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  const double eta = fraction > 0.01 && !final ? elapsed * (1.0 - fraction) / fraction : 0.0;
  constexpr int kWidth = 28;
  const int filled = static_cast<int>(fraction * kWidth);
  std::string bar(static_cast<std::size_t>(filled), '#');
  bar.resize(kWidth, '.');
  if (tty_) {
    std::fprintf(stderr, "\r%s [%s] %3.0f%%  %s  %.0fs%s\033[K", label_.c_str(), bar.c_str(), 100.0 * fraction,
                 note.c_str(), final ? elapsed : eta, final ? "" : " left");
    if (final) std::fputc('\n', stderr);
  } else {
    std::fprintf(stderr, "%s %3.0f%%  %s  (%.1fs)\n", label_.c_str(), 100.0 * fraction, note.c_str(), elapsed);
  }
  std::fflush(stderr);
}

}  // namespace intentloop
