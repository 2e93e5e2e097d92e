#pragma once
// The predictor as a DDS node (`intentloop predictor serve`): it builds its
// lane graph from the LaneMap topic alone, answers every Scene with
// Predictions (all targets in one call), logs its latency, and keeps serving
// through bad samples.

#include <atomic>
#include <cstdio>
#include <memory>
#include <string>

#include "bridge/dds/endpoint.hpp"
#include "predictor/predictor.hpp"
#include "predictor/intents/static_intents.hpp"

namespace intentloop::dds {

struct PredictorNodeOptions {
  std::string predictor = "cv";  ///< make_predictor's names.
  IntentMode intents = IntentMode::mixed;
  StaticIntents static_intents = default_static_intents();
  int threads = 1;               ///< make_predictor's threads.
  DomainOptions domain;
  std::FILE* log = stderr;       ///< One line per map, bad sample and 100 scenes (latency).
};

struct PredictorNodeStats {
  std::size_t scenes = 0, rejected = 0, maps = 0;
};

/// Serves until `stop` becomes true (checked at least every 100 ms).
/// Throws DdsError when DDS itself fails, std::invalid_argument for an unknown
/// predictor.
PredictorNodeStats serve_predictions(const PredictorNodeOptions& options, const std::atomic<bool>& stop);

}  // namespace intentloop::dds
