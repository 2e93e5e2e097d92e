#include "common/progress.hpp"

#include <unistd.h>

#include <algorithm>
#include <cstdio>

namespace intentloop {

StatusLine::StatusLine(bool enabled, std::chrono::milliseconds tty_interval)
    : enabled_(enabled), tty_(::isatty(STDERR_FILENO) != 0), interval_(tty_interval) {}

void StatusLine::show(const std::string& text, std::uint64_t news, bool final) {
  if (!enabled_) return;
  const auto now = std::chrono::steady_clock::now();
  if (!final && (tty_ ? now - last_draw_ < interval_ : news == last_news_)) return;
  last_draw_ = now;
  last_news_ = news;
  if (tty_) {
    std::fprintf(stderr, "\r%s\033[K", text.c_str());
    if (final) std::fputc('\n', stderr);
  } else {
    std::fprintf(stderr, "%s\n", text.c_str());
  }
  std::fflush(stderr);
}

Progress::Progress(std::string label, double total, bool enabled)
    : label_(std::move(label)), total_(std::max(total, 1e-9)), line_(enabled, std::chrono::milliseconds(100)),
      start_(std::chrono::steady_clock::now()) {}

void Progress::update(double done, const std::string& note) {
  const auto decile = static_cast<std::uint64_t>(10.0 * std::clamp(done / total_, 0.0, 1.0));
  line_.show(text(done, note, false), decile);
}

void Progress::finish(const std::string& note) { line_.show(text(total_, note, true), ~std::uint64_t{1}, true); }

std::string Progress::text(double done, const std::string& note, bool final) const {
  const double fraction = std::clamp(done / total_, 0.0, 1.0);
  const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  char buffer[512];
  if (!line_.tty()) {
    std::snprintf(buffer, sizeof buffer, "%s %3.0f%%  %s  (%.1fs)", label_.c_str(), 100.0 * fraction, note.c_str(), elapsed);
    return buffer;
  }
  const double eta = fraction > 0.01 && !final ? elapsed * (1.0 - fraction) / fraction : 0.0;
  constexpr int kWidth = 28;
  std::string bar(static_cast<std::size_t>(fraction * kWidth), '#');
  bar.resize(kWidth, '.');
  std::snprintf(buffer, sizeof buffer, "%s [%s] %3.0f%%  %s  %.0fs%s", label_.c_str(), bar.c_str(), 100.0 * fraction, note.c_str(),
                final ? elapsed : eta, final ? "" : " left");
  return buffer;
}

}  // namespace intentloop
