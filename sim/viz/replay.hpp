#pragma once
// A closed-loop run as a video (`drive --replay`, `intentloop replay`): one
// frame per tick, drawn with cairo (sim/viz/figure.hpp) around the ego, encoded
// by ffmpeg into .mp4 or .gif, written atomically when the run is over.

#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "bridge/sumo/sumo_session.hpp"
#include "predictor/map/lane_graph.hpp"
#include "sim/ego/planner.hpp"

namespace intentloop {

/// What one frame shows.
struct ReplayFrame {
  double time_s = 0.0;
  const AgentState* ego = nullptr;
  const std::vector<AgentState>* agents = nullptr;        ///< Everyone in the simulation.
  const std::vector<PredictedAgent>* predictions = nullptr;  ///< The modes the planner saw.
  std::vector<std::vector<PlannedPose>> proposals;        ///< Every proposal (conflict-stop: its one plan).
  std::size_t chosen = 0;                                 ///< The proposal it drives.
  std::string decision;                                   ///< "idm 0.6", "stop", "emergency", "sumo", ...
  std::string braking_for;                                ///< The agent it brakes for; "".
  std::size_t conflict_brakes = 0;                        ///< So far in the run.
};

class ReplayWriter {
 public:
  /// Starts ffmpeg writing `out` (.mp4 or .gif) at 10 frames per second, a
  /// `view_m` square around the ego at `size_px`. Throws std::runtime_error
  /// for another extension or when ffmpeg cannot start.
  ReplayWriter(std::filesystem::path out, const LaneGraph& graph, double view_m = 120.0, int size_px = 720);
  ~ReplayWriter();  ///< Unfinished: ffmpeg is stopped and nothing is written.
  ReplayWriter(const ReplayWriter&) = delete;
  ReplayWriter& operator=(const ReplayWriter&) = delete;

  void frame(const ReplayFrame& f);
  /// Closes the stream and moves the video into place; throws naming the file when ffmpeg failed.
  void finish();
  int frames() const { return frames_; }

 private:
  void draw_lanes_near(class Figure& figure, const Eigen::Vector2d& lo, const Eigen::Vector2d& hi) const;

  std::filesystem::path out_, tmp_;
  const LaneGraph& graph_;
  double view_m_;
  int size_px_;
  int width_px_ = 0, height_px_ = 0;
  std::FILE* pipe_ = nullptr;
  int frames_ = 0;
};

}  // namespace intentloop
