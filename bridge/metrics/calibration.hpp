#pragma once
// Temperature scaling of the top mode's probability (Guo et al., 2017, for
// one scalar per class): the temperature T that makes the highest-scored
// mode's tempered probability, s_top^(1/T) / sum_i s_i^(1/T) over an object's
// first 6 normalised scores, the best predictor of whether that mode matches
// (WOMD's miss thresholds at the horizon), by log loss. Fitted on validation
// data (`intentloop calibrate`); METRICS.md defines the match and the ECE.

#include <cstddef>
#include <vector>

#include "bridge/metrics/motion_metrics.hpp"

namespace intentloop {

/// Temperatures searched: log-uniform over [kMinTemperature, kMaxTemperature], then refined.
inline constexpr double kMinTemperature = 0.05, kMaxTemperature = 20.0;
/// Below this many scored objects of a class (with two modes or more) the class keeps T = 1.
inline constexpr std::size_t kMinCalibrationObjects = 50;

struct TemperatureFit {
  double temperature = 1.0;
  std::size_t objects = 0;  ///< Of the class, with 2+ modes and a valid ground truth at the horizon.
  bool fitted = false;      ///< False: too few objects, T stays 1.
  double hit_rate = 0.0;    ///< How often the top mode matches.
  double confidence_before = 0.0, confidence_after = 0.0;  ///< Mean top-mode probability.
  double log_loss_before = 0.0, log_loss_after = 0.0;
  double ece_before = 0.0, ece_after = 0.0;  ///< In kCalibrationBins bins, as evaluate_motion's.
};

/// Fits the class's temperature over `objects` at `horizon`.
TemperatureFit fit_top_mode_temperature(const std::vector<ObjectPrediction>& objects, AgentClass agent_class,
                                        const Horizon& horizon = kHorizons[2]);

}  // namespace intentloop
