#pragma once
// `intentloop demo`: the quick start's open-loop job on the built-in default
// scenario (scenarios/grid_small.yaml): compile it, draw the map, record it in
// SUMO, and show the static, dynamic and mixed intention points of a recorded
// vehicle with its ground-truth future, then of one about to violate a rule.

#include <filesystem>
#include <string>

namespace intentloop {

struct DemoOptions {
  std::filesystem::path scenario;
  std::filesystem::path out_dir = "out/demo";
  std::filesystem::path cache_dir = "build/cache";
  std::string model;                    ///< A trained model whose six modes the figures draw; "none" for none.
  std::filesystem::path static_intents; ///< The static intention points (a JSON file).
};

/// Writes map_info.json, map.png, the dataset, intents.{png,json} and
/// intents_violation.{png,json} into out_dir, with a step line per stage on stdout.
void run_demo(const DemoOptions& options);

}  // namespace intentloop
