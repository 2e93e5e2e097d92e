#pragma once
// `intentloop run`: drive SUMO as `record` does, ask a predictor about a scene
// at every prediction tick (in this process, or over DDS), and score the
// predictions against the futures SUMO then produces, with eval's metrics,
// splits and reports.

#include <cstdint>
#include <filesystem>
#include <string>

#include "bridge/dds/endpoint.hpp"
#include "bridge/sumo/sumo_session.hpp"
#include "predictor/intents/intent_generator.hpp"
#include "sim/scenario/scenario.hpp"

namespace intentloop {

enum class Transport { inproc, dds };

struct RunOptions {
  std::string predictor = "intent-kinematic";  ///< make_predictor's names.
  IntentMode intents = IntentMode::mixed;
  int threads = 1;                             ///< The predictor's threads, in process or in the spawned node.
  std::filesystem::path static_intents;        ///< Empty: the built-in set ("builtin").
  Transport transport = Transport::inproc;
  bool spawn = false;                          ///< dds: start `intentloop predictor serve` for the run.
  std::filesystem::path intentloop_binary;     ///< What --spawn starts.
  dds::DomainOptions domain;
  double tick_s = 0.1;                         ///< Between prediction ticks (a multiple of the step).
  double timeout_s = 10.0;                     ///< A tick's predictions must arrive within this.
  bool dump = false;                           ///< Also write data.h5 and predictions.h5.
  SessionOptions session;
  std::filesystem::path cache_dir = "build/cache";
  bool progress = true;
};

/// One seed of `scenario` (its own unless `seed` is given). Writes
/// metrics.json, samples.csv, report.md (and with dump, data.h5 and
/// predictions.h5) into `out_dir`, each atomically and only at the end: a
/// failed run leaves none of them. A predictor that does not answer a tick in
/// time fails the run with an error naming the predictor and the tick.
void run_live(const Scenario& scenario, std::uint64_t seed, const RunOptions& options, const std::filesystem::path& out_dir);

}  // namespace intentloop
