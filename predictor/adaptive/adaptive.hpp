#pragma once
// Adaptive intents (`--intents adaptive`): per target, the dynamic-point
// predictor where the target's last second followed the road graph, and
// another predictor (static or mixed points) where it did not. Dynamic points
// only cover legal driving (the paper's finding b); a target already off the
// graph is better served by points that are not tied to it.
//
// Conformity, from the history alone (no future is looked at): the vehicle is
// associated with a lane at t, and every position of its last second lies
// within `max_deviation_m` of the road graph expanded (1 s, speed limit + 15
// mph) from its association one second earlier. Speeding beyond the margin,
// leaving the lanes, a wrong-way or U-turn start all move it off that graph.
// The tolerance is fitted on validation data (`intentloop fit-adaptive`).

#include <cmath>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>

#include "predictor/predictor.hpp"

namespace intentloop {

/// Bundle file in an adaptive model folder.
inline constexpr const char* kAdaptiveFileName = "adaptive.yaml";

struct ConformityParams {
  double max_deviation_m = 1.0;  ///< Tolerance of the last second to the road graph (fitted: fit-adaptive).
  double history_s = 1.0;        ///< How far back the check looks (the whole history).
};

/// How far the target's last `history_s` strayed from the road graph reachable
/// from where it was at its start (the largest distance of a valid history
/// position to that graph). Infinite when the target is no vehicle, or either
/// end of that second has no lane association (the generator's rules).
double history_road_graph_deviation_m(const IntentGenerator& generator, const AgentHistory& agent, double history_s = 1.0);

/// The rule itself, for a deviation already measured: finite and within the
/// tolerance. fit-adaptive scores candidate tolerances with it, so the fit and
/// a run cannot disagree.
inline bool deviation_conforms(double deviation_m, double max_deviation_m) {
  return std::isfinite(deviation_m) && deviation_m <= max_deviation_m;
}

/// Whether the dynamic predictor answers for `agent`: deviation_conforms of its history's deviation.
bool conforms_to_road_graph(const IntentGenerator& generator, const AgentHistory& agent, const ConformityParams& params);

/// Each target to `conforming` or `otherwise`; the outputs say
/// mode_requested adaptive, mode_used what answered, and fallback
/// history_off_road_graph for a vehicle sent to `otherwise` for its history.
std::unique_ptr<Predictor> make_adaptive(std::unique_ptr<Predictor> conforming, std::unique_ptr<Predictor> otherwise,
                                         const IntentGenerator& generator, ConformityParams params);

/// What adaptive.yaml holds: the two trained models (absolute paths) and the
/// tolerance. The file also holds each model file's content hash, so that a
/// bundle whose models were retrained since the fit is refused, not run.
struct AdaptiveBundle {
  std::filesystem::path conforming;  ///< A model trained with dynamic points; run with dynamic points.
  std::filesystem::path otherwise;   ///< A model run in the mode it was trained in.
  ConformityParams conformity;
  /// Content hashes of the two model files as fitted (model_weights_hash); empty: hashed when saved.
  std::string conforming_hash, otherwise_hash;
};

/// The content hash of a model folder's (or file's) weights.
std::string model_weights_hash(const std::filesystem::path& model);

/// Whether `name` is a folder holding adaptive.yaml.
bool is_adaptive_bundle(const std::string& name);
/// Reads `folder`/adaptive.yaml (model paths relative to the folder). Throws
/// std::runtime_error naming the file and key on bad content, and naming the
/// model when its weights are not those the bundle was fitted with.
AdaptiveBundle load_adaptive_bundle(const std::filesystem::path& folder);
/// Writes `folder`/adaptive.yaml atomically, the models relative to the folder, with their hashes.
void save_adaptive_bundle(const AdaptiveBundle& bundle, const std::filesystem::path& folder, const std::string& comment);

/// The bundle's two models as one adaptive predictor over `generator`.
std::unique_ptr<Predictor> make_adaptive_predictor(const AdaptiveBundle& bundle, const IntentGenerator& generator, int threads);

}  // namespace intentloop
