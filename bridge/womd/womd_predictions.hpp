#pragma once
// A foreign model's predictions in WOMD's submission layout
// (MotionChallengeSubmission, bridge/womd/womd.proto), as a Predictor that
// `eval --predictions` scores like any other (bridge/womd/WOMD.md).

#include <filesystem>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "predictor/predictor.hpp"

namespace intentloop {
struct DatasetRun;
}  // namespace intentloop

namespace intentloop::womd {

struct SubmittedMode {
  std::vector<float> x, y;  ///< 16 points at 2 Hz (t + 0.5 s … t + 8 s), or 80 at 10 Hz.
  float confidence = 0;
};

struct Submission {
  std::string source;       ///< The files, for messages.
  /// scenario_id -> object_id -> up to six modes, as submitted.
  std::map<std::string, std::map<int, std::vector<SubmittedMode>>> scenarios;
};

/// Reads serialized MotionChallengeSubmission protos (a submission's shards).
/// Throws std::runtime_error naming the file, scenario and object for a file
/// that does not parse, a trajectory that is not 16 or 80 finite points, an
/// object or scenario given twice, or joint (interaction) predictions.
Submission read_submission(const std::vector<std::filesystem::path>& files);

/// The submission's predictions for the scenes of `run`, its agents' object
/// ids from object_ids (womd_export.hpp) of the dataset read with its
/// neighbours, before any sample is left out. Modes come best first, their
/// confidences normalised to probabilities; 2 Hz points are joined linearly
/// (from the target's position at t) to 10 Hz. predict() throws naming the
/// scenario and object it lacks.
std::unique_ptr<Predictor> make_submission_predictor(std::shared_ptr<const Submission> submission, const DatasetRun& run,
                                                     std::map<std::string, int> object_ids);

}  // namespace intentloop::womd
