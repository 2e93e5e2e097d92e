#include "sim/viz/replay.hpp"

#include <signal.h>
#include <sys/wait.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>

#include "sim/ego/spec.hpp"
#include "sim/viz/figure.hpp"
#include "sim/viz/map_view.hpp"

namespace intentloop {
namespace {

constexpr int kFramesPerSecond = 10;  // one per 0.1 s tick: real time

std::string shell_quoted(const std::string& s) {
  std::string q = "'";
  for (const char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

const Rgba kEgo{0.85, 0.1, 0.1, 1.0}, kAgent{0.35, 0.35, 0.4, 0.9}, kBrakedFor{1.0, 0.55, 0.0, 1.0}, kMode{0.1, 0.3, 0.85, 1.0};

}  // namespace

ReplayWriter::ReplayWriter(std::filesystem::path out, const LaneGraph& graph, double view_m, int size_px)
    : out_(std::move(out)), graph_(graph), view_m_(view_m), size_px_(size_px) {
  const std::string ext = out_.extension().string();
  if (ext != ".mp4" && ext != ".gif") throw std::runtime_error(out_.string() + ": a replay is .mp4 or .gif, not '" + ext + "'");
  tmp_ = out_.parent_path() / ("." + out_.stem().string() + ".partial" + ext);
}

ReplayWriter::~ReplayWriter() {
  if (pipe_) {
    pclose(pipe_);
    std::error_code ignored;
    std::filesystem::remove(tmp_, ignored);
  }
}

void ReplayWriter::draw_lanes_near(Figure& figure, const Eigen::Vector2d& lo, const Eigen::Vector2d& hi) const {
  for (const Lane& lane : graph_.lanes()) {
    const bool near = std::any_of(lane.shape.begin(), lane.shape.end(), [&](const Eigen::Vector2d& p) {
      return p.x() > lo.x() - 50.0 && p.x() < hi.x() + 50.0 && p.y() > lo.y() - 50.0 && p.y() < hi.y() + 50.0;
    });
    if (near) figure.band(lane.shape, lane_colour(lane), lane.width_m);
  }
}

void ReplayWriter::frame(const ReplayFrame& f) {
  const Eigen::Vector2d half = Eigen::Vector2d::Constant(0.5 * view_m_);
  const Eigen::Vector2d lo = f.ego->centre_m - half, hi = f.ego->centre_m + half;
  Figure figure(lo, hi, size_px_);
  draw_lanes_near(figure, lo, hi);
  // Every proposal faint, the chosen one bold.
  for (std::size_t i = 0; i < f.proposals.size(); ++i) {
    std::vector<Eigen::Vector2d> path{f.ego->centre_m};
    for (const PlannedPose& q : f.proposals[i]) path.push_back(q.centre_m);
    figure.polyline(path, i == f.chosen ? Rgba{0.85, 0.1, 0.1, 0.9} : Rgba{0.85, 0.1, 0.1, 0.18}, i == f.chosen ? 3.0 : 1.5);
  }
  // Each agent's modes, as opaque as they are likely; the one braked for in orange.
  if (f.predictions) {
    for (const PredictedAgent& a : *f.predictions) {
      const Rgba base = a.id == f.braking_for ? kBrakedFor : kMode;
      for (const Trajectory& mode : a.prediction.modes) {
        std::vector<Eigen::Vector2d> path(mode.xy.begin(), mode.xy.end());
        figure.polyline(path, {base.r, base.g, base.b, 0.1 + 0.8 * std::clamp(mode.score, 0.0, 1.0)}, 1.5);
      }
    }
  }
  for (const AgentState& a : *f.agents) {
    if (a.id == kEgoId) continue;
    const Rgba outline = a.id == f.braking_for ? kBrakedFor : Rgba{0, 0, 0, 0.8};
    if (a.agent_class == AgentClass::pedestrian) figure.dot(a.centre_m, 4.0, kAgent, outline);
    else figure.box(a.centre_m, a.heading_rad, a.length_m, a.width_m, kAgent, outline);
  }
  figure.box(f.ego->centre_m, f.ego->heading_rad, f.ego->length_m, f.ego->width_m, kEgo, {0, 0, 0, 1});
  char text[256];
  std::snprintf(text, sizeof text, "t %.1f s   ego %.1f m/s   %s%s%s   conflict brakes %zu", f.time_s, f.ego->speed_mps,
                f.decision.c_str(), f.braking_for.empty() ? "" : " for ", f.braking_for.c_str(), f.conflict_brakes);
  figure.label_px(10, 22, text, 15);
  figure.scale_bar();
  int w = 0, h = 0;
  const std::string rgb = figure.rgb24(w, h);
  if (!pipe_) {
    width_px_ = w;
    height_px_ = h;
    const std::string codec = out_.extension() == ".gif" ? "-vf 'split[a][b];[a]palettegen[p];[b][p]paletteuse'"
                                                         : "-c:v libx264 -pix_fmt yuv420p -preset veryfast -crf 26 -threads 1";
    const std::string cmd = "ffmpeg -hide_banner -loglevel error -y -f rawvideo -pix_fmt rgb24 -s " + std::to_string(w) + "x" +
                            std::to_string(h) + " -r " + std::to_string(kFramesPerSecond) + " -i - -an " + codec + " " +
                            shell_quoted(tmp_.string());
    pipe_ = popen(cmd.c_str(), "w");
    if (!pipe_) throw std::runtime_error(out_.string() + ": cannot start ffmpeg (scripts/install-deps.sh installs it)");
  }
  if (w != width_px_ || h != height_px_) throw std::logic_error("replay: the frame size changed");
  if (std::fwrite(rgb.data(), 1, rgb.size(), pipe_) != rgb.size()) {
    throw std::runtime_error(out_.string() + ": ffmpeg stopped taking frames at frame " + std::to_string(frames_));
  }
  ++frames_;
}

void ReplayWriter::finish() {
  if (!pipe_) throw std::runtime_error(out_.string() + ": no frame to write (the ego never drove)");
  const int status = pclose(pipe_);
  pipe_ = nullptr;
  if (status != 0) {
    std::error_code ignored;
    std::filesystem::remove(tmp_, ignored);
    throw std::runtime_error(out_.string() + ": ffmpeg failed (status " + std::to_string(status) +
                             "; is it installed? scripts/install-deps.sh)");
  }
  std::filesystem::rename(tmp_, out_);
}

}  // namespace intentloop
