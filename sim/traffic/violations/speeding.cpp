// Speeding: SUMO's own driver with a raised speed factor (SUMO caps setSpeed
// at the limit) and acceleration, on an open road, for a while.

#include <algorithm>
#include <limits>

#include "sim/traffic/violations/kind.hpp"

namespace intentloop::violations {
namespace {

class SpeedingRun final : public Running {
 public:
  SpeedingRun(std::size_t record, const Road& road, double saved_speed_factor, double saved_accel_mps2, double end_at_s,
              double label_over_limit_mps)
      : Running(record), road_(road), saved_speed_factor_(saved_speed_factor), saved_accel_mps2_(saved_accel_mps2),
        end_at_s_(end_at_s), label_over_limit_mps_(label_over_limit_mps) {}

  bool advance(const AgentState& agent, const Frame& frame, SumoSession& session, RecordBook& book) override {
    const double t = frame.time_s;
    // Labelled only while it actually speeds: above the limit by the threshold.
    const auto lane = road_.graph().find_lane(agent.lane_id);
    const double limit = lane ? road_.graph().lane(*lane).speed_limit_mps : std::numeric_limits<double>::infinity();
    const bool above = agent.speed_mps > limit + label_over_limit_mps_;
    if (above && !book.phase_open(record())) book.open_phase(record(), ViolationPhase::over_limit, t, 1.0);
    if (!above && book.phase_open(record())) book.close_phase(record(), t);
    if (!restored_ && t >= end_at_s_) {
      session.set_speed_factor(agent.id, saved_speed_factor_);
      session.set_max_accel(agent.id, saved_accel_mps2_);
      restored_ = true;
      book.at(record()).end_s = t;
    }
    // After the settings are back it slows down; the label follows until it is no longer above.
    return !restored_ || (book.phase_open(record()) && t < end_at_s_ + 20.0);
  }

 private:
  const Road& road_;
  double saved_speed_factor_, saved_accel_mps2_, end_at_s_, label_over_limit_mps_;
  bool restored_ = false;  // settings back, still labelled while above the threshold
};

class Speeding final : public Kind {
 public:
  explicit Speeding(const Road& road) : road_(road) {}
  bool scripted() const override { return false; }

  std::unique_ptr<Running> try_start(const ViolationSpec& v, const AgentState& a, const Where& w, const Frame& frame,
                                     SumoSession& session, RecordBook& book) const override {
    const Lane& lane = road_.graph().lane(w.lane);
    if (a.speed_mps < 0.6 * lane.speed_limit_mps || lane.speed_limit_mps <= 0.0) return nullptr;
    if (session.leader(a.id, 80.0)) return nullptr;  // speeding needs an open road
    const double saved_speed_factor = session.speed_factor(a.id), saved_accel_mps2 = session.max_accel(a.id);
    const double t = frame.time_s;
    const std::size_t record =
        book.add(a.id, ViolationType::speeding, t, lane.id + ", aims for " + fmt3(lane.speed_limit_mps + v.over_limit_mps) + " m/s");
    session.set_speed_factor(a.id, (lane.speed_limit_mps + v.over_limit_mps) / lane.speed_limit_mps);
    session.set_max_accel(a.id, std::max(saved_accel_mps2, v.limits.max_accel_mps2));
    return std::make_unique<SpeedingRun>(record, road_, saved_speed_factor, saved_accel_mps2, t + v.duration_s, v.label_over_limit_mps);
  }

 private:
  const Road& road_;
};

}  // namespace

std::unique_ptr<Kind> make_speeding(const Road& road) { return std::make_unique<Speeding>(road); }

}  // namespace intentloop::violations
