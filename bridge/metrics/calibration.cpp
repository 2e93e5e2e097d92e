#include "bridge/metrics/calibration.hpp"

#include <algorithm>
#include <array>
#include <cmath>

namespace intentloop {
namespace {

struct TopMode {
  std::array<double, kMaxModes> log_score{};  // of the normalised scores; [0] is the top mode's
  std::size_t modes = 0;
  bool hit = false;
};

// The object's first 6 scores normalised (as evaluate_motion's), the top one first.
TopMode top_mode_of(const ObjectPrediction& obj, const Horizon& horizon) {
  TopMode t;
  t.modes = std::min<std::size_t>(obj.predictions.size(), kMaxModes);
  double total = 0.0;
  std::size_t top = 0;
  for (std::size_t m = 0; m < t.modes; ++m) {
    total += obj.predictions[m].score;
    if (obj.predictions[m].score > obj.predictions[top].score) top = m;  // the first of equals, as a stable sort
  }
  std::size_t k = 1;
  for (std::size_t m = 0; m < t.modes; ++m) {
    const double s = total > 0.0 ? obj.predictions[m].score / total : 1.0 / static_cast<double>(t.modes);
    t.log_score[m == top ? 0 : k++] = std::log(std::max(s, 1e-300));
  }
  const GtState& gt = obj.future[static_cast<std::size_t>(horizon.future_index())];
  t.hit = is_match(obj.predictions[top].xy[static_cast<std::size_t>(horizon.prediction_step)], gt, horizon.lateral_threshold_m,
                   horizon.longitudinal_threshold_m, speed_scale(obj.current.velocity_mps.norm()));
  return t;
}

double tempered_top(const TopMode& t, double temperature) {
  double most = t.log_score[0];
  for (std::size_t m = 1; m < t.modes; ++m) most = std::max(most, t.log_score[m]);
  double sum = 0.0;
  for (std::size_t m = 0; m < t.modes; ++m) sum += std::exp((t.log_score[m] - most) / temperature);
  return std::exp((t.log_score[0] - most) / temperature) / sum;
}

struct Quality {
  double log_loss = 0.0, ece = 0.0, confidence = 0.0;
};

Quality quality_at(const std::vector<TopMode>& tops, double temperature) {
  std::array<double, kCalibrationBins> bin_score{}, bin_hits{};
  Quality q;
  for (const TopMode& t : tops) {
    const double c = std::clamp(tempered_top(t, temperature), 1e-12, 1.0 - 1e-12);
    q.log_loss -= t.hit ? std::log(c) : std::log(1.0 - c);
    q.confidence += c;
    const auto bin = static_cast<std::size_t>(std::clamp(static_cast<int>(c * kCalibrationBins), 0, kCalibrationBins - 1));
    bin_score[bin] += c;
    bin_hits[bin] += t.hit ? 1.0 : 0.0;
  }
  for (int b = 0; b < kCalibrationBins; ++b) q.ece += std::abs(bin_hits[static_cast<std::size_t>(b)] - bin_score[static_cast<std::size_t>(b)]);
  const double n = static_cast<double>(tops.size());
  q.log_loss /= n, q.ece /= n, q.confidence /= n;
  return q;
}

// The log loss's minimum over log T: a grid (T = 1 on it), then golden
// sections inside the best grid point's neighbours.
double best_temperature(const std::vector<TopMode>& tops) {
  const double lo = std::log(kMinTemperature), hi = std::log(kMaxTemperature);
  constexpr int kGrid = 120;
  const double step = (hi - lo) / kGrid;
  std::vector<double> grid;
  for (int i = 0; i <= kGrid; ++i) grid.push_back(lo + step * i);
  grid.push_back(0.0);
  std::sort(grid.begin(), grid.end());
  auto loss = [&](double u) { return quality_at(tops, std::exp(u)).log_loss; };
  std::size_t best = 0;
  double best_loss = loss(grid[0]);
  for (std::size_t i = 1; i < grid.size(); ++i) {
    const double l = loss(grid[i]);
    if (l < best_loss) best = i, best_loss = l;
  }
  double a = grid[best > 0 ? best - 1 : 0], b = grid[std::min(best + 1, grid.size() - 1)];
  const double phi = 0.5 * (std::sqrt(5.0) - 1.0);
  double best_u = grid[best];
  for (int i = 0; i < 40; ++i) {
    const double x = b - phi * (b - a), y = a + phi * (b - a);
    const double lx = loss(x), ly = loss(y);
    if (lx < best_loss) best_u = x, best_loss = lx;
    if (ly < best_loss) best_u = y, best_loss = ly;
    (lx < ly ? b : a) = lx < ly ? y : x;
  }
  return std::exp(best_u);
}

}  // namespace

TemperatureFit fit_top_mode_temperature(const std::vector<ObjectPrediction>& objects, AgentClass agent_class, const Horizon& horizon) {
  std::vector<TopMode> tops;
  for (const ObjectPrediction& obj : objects) {
    if (obj.agent_class != agent_class || obj.predictions.size() < 2) continue;
    if (!obj.future[static_cast<std::size_t>(horizon.future_index())].valid) continue;
    tops.push_back(top_mode_of(obj, horizon));
  }
  TemperatureFit fit;
  fit.objects = tops.size();
  if (tops.empty()) return fit;
  for (const TopMode& t : tops) fit.hit_rate += t.hit ? 1.0 : 0.0;
  fit.hit_rate /= static_cast<double>(tops.size());
  fit.fitted = tops.size() >= kMinCalibrationObjects;
  if (fit.fitted) fit.temperature = best_temperature(tops);
  const Quality before = quality_at(tops, 1.0), after = quality_at(tops, fit.temperature);
  fit.confidence_before = before.confidence, fit.confidence_after = after.confidence;
  fit.log_loss_before = before.log_loss, fit.log_loss_after = after.log_loss;
  fit.ece_before = before.ece, fit.ece_after = after.ece;
  return fit;
}

}  // namespace intentloop
