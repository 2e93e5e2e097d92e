#pragma once
// The one time base of intentloop: SUMO steps, samples, histories, futures and
// the WOMD prediction steps all assume 10 Hz. Scenarios with another step
// length are rejected (sim/scenario/scenario.cpp), so nothing else needs to know.

#include <cmath>
#include <cstdint>

namespace intentloop {

inline constexpr double kStepLength_s = 0.1;  ///< 10 Hz.
inline constexpr int kHistorySteps = 11;      ///< t - 1.0 s … t; index 10 is t.
inline constexpr int kFutureSteps = 80;       ///< t + 0.1 s … t + 8.0 s.
inline constexpr int kPredictionSteps = 16;   ///< WOMD's 2 Hz steps: t + 0.5 s … t + 8.0 s.
inline constexpr int kFutureStepsPerPredictionStep = kFutureSteps / kPredictionSteps;  ///< 5.

/// The 10 Hz tick of a time: its whole number of steps since 0 s (the key
/// that ties a prediction made at a tick to the sample cut then).
inline std::int64_t tick_index(double time_s) { return std::llround(time_s * 10.0); }

/// The 0-based 10 Hz future index of a 0-based 2 Hz prediction step: 0 -> 4
/// (0.5 s), 5 -> 29 (3 s), 9 -> 49 (5 s), 15 -> 79 (8 s).
constexpr int future_index_of(int prediction_step) {
  return kFutureStepsPerPredictionStep * (prediction_step + 1) - 1;
}

}  // namespace intentloop
