#include "bridge/metrics/motion_metrics.hpp"

#include "common/math_util.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <numbers>
#include <stdexcept>
#include <string>

namespace intentloop {
namespace {

constexpr double kNan = std::numeric_limits<double>::quiet_NaN();


// Mean over cells that have a value (count > 0).
double mean_of(const std::array<MetricCell, 3>& cells, double MetricCell::*field, std::size_t MetricCell::*count) {
  double sum = 0.0;
  int n = 0;
  for (const MetricCell& c : cells) {
    if (c.*count == 0 || std::isnan(c.*field)) continue;
    sum += c.*field;
    ++n;
  }
  return n > 0 ? sum / n : kNan;
}

}  // namespace

const char* to_string(TrajectoryBucket bucket) {
  static constexpr const char* kNames[] = {"stationary", "straight",  "straight_left", "straight_right",
                                           "left_u_turn", "left_turn", "right_u_turn",  "right_turn"};
  return kNames[static_cast<int>(bucket)];
}

const char* to_string(BucketRules rules) { return rules == BucketRules::womd2024 ? "2024" : "mtr"; }

std::optional<BucketRules> bucket_rules_from_string(const std::string& name) {
  if (name == "2024") return BucketRules::womd2024;
  if (name == "mtr") return BucketRules::mtr;
  return std::nullopt;
}

namespace {

// The classifier of 2021 to February 2024 (waymo-open-dataset ae21353,
// ac922b6), which MTR evaluated with.
TrajectoryBucket classify_mtr(double dx, double dy, double distance, double heading_change, double max_speed) {
  constexpr double kMaxStationarySpeed = 2.0, kMaxStationaryDistance = 5.0, kMaxStraightLateral = 5.0;
  constexpr double kMaxStraightHeading = std::numbers::pi / 6.0, kUTurnLongitudinal = -5.0;
  if (max_speed < kMaxStationarySpeed && distance < kMaxStationaryDistance) return TrajectoryBucket::stationary;
  if (std::abs(heading_change) < kMaxStraightHeading) {
    if (std::abs(dy) < kMaxStraightLateral) return TrajectoryBucket::straight;
    return dy < 0.0 ? TrajectoryBucket::straight_right : TrajectoryBucket::straight_left;
  }
  if (heading_change < -kMaxStraightHeading && dy < 0.0) {
    return dx < kUTurnLongitudinal ? TrajectoryBucket::right_u_turn : TrajectoryBucket::right_turn;
  }
  return dx < kUTurnLongitudinal ? TrajectoryBucket::left_u_turn : TrajectoryBucket::left_turn;
}

}  // namespace

bool classify_trajectory(const GtState& current, const std::array<GtState, kFutureSteps>& future, TrajectoryBucket& bucket,
                         BucketRules rules) {
  if (!current.valid) return false;
  int last = -1;
  for (int i = 79; i >= 0; --i) {
    if (future[static_cast<std::size_t>(i)].valid) {
      last = i;
      break;
    }
  }
  if (last < 0) return false;
  const GtState& end = future[static_cast<std::size_t>(last)];
  const Eigen::Vector2d delta = end.xy - current.xy;
  const double c = std::cos(current.heading_rad), s = std::sin(current.heading_rad);
  const double dx = c * delta.x() + s * delta.y();
  const double dy = -s * delta.x() + c * delta.y();
  const double distance = delta.norm();
  const double max_speed = std::max(current.velocity_mps.norm(), end.velocity_mps.norm());
  if (rules == BucketRules::mtr) {
    // Not normalised in that version.
    bucket = classify_mtr(dx, dy, distance, end.heading_rad - current.heading_rad, max_speed);
    return true;
  }
  const double heading_change = wrap_angle_rad(end.heading_rad - current.heading_rad);
  constexpr double kMaxStationarySpeed = 2.0, kMaxStationaryDistance = 3.0, kMaxStraightLateral = 2.5;
  constexpr double kMaxStraightHeading = std::numbers::pi / 6.0, kUTurnLongitudinal = 0.0;
  if (max_speed < kMaxStationarySpeed && distance < kMaxStationaryDistance) {
    bucket = TrajectoryBucket::stationary;
  } else if (std::abs(heading_change) < kMaxStraightHeading) {
    bucket = std::abs(dy) < kMaxStraightLateral ? TrajectoryBucket::straight
             : dy < 0.0                         ? TrajectoryBucket::straight_right
                                                : TrajectoryBucket::straight_left;
  } else if (dy < 0.0) {
    bucket = dx < kUTurnLongitudinal ? TrajectoryBucket::right_u_turn : TrajectoryBucket::right_turn;
  } else {
    bucket = dx < kUTurnLongitudinal ? TrajectoryBucket::left_u_turn : TrajectoryBucket::left_turn;
  }
  return true;
}

double speed_scale(double speed_mps) {
  constexpr double kLowSpeed = 1.4, kHighSpeed = 11.0, kLowScale = 0.5, kHighScale = 1.0;
  if (speed_mps < kLowSpeed) return kLowScale;
  if (speed_mps > kHighSpeed) return kHighScale;
  return kLowScale + (kHighScale - kLowScale) * (speed_mps - kLowSpeed) / (kHighSpeed - kLowSpeed);
}

bool is_match(const Eigen::Vector2d& predicted, const GtState& gt, double lateral_threshold_m, double longitudinal_threshold_m,
              double scale) {
  const Eigen::Vector2d d = predicted - gt.xy;
  const double c = std::cos(gt.heading_rad), s = std::sin(gt.heading_rad);
  const double longitudinal = c * d.x() + s * d.y();
  const double lateral = -s * d.x() + c * d.y();
  // The official code divides the errors by the scale; the same as scaling the thresholds.
  return std::abs(lateral) / scale <= lateral_threshold_m && std::abs(longitudinal) / scale <= longitudinal_threshold_m;
}

double average_precision(std::vector<PrEntry> entries, std::size_t ground_truths) {
  if (ground_truths == 0) return kNan;
  std::stable_sort(entries.begin(), entries.end(), [](const PrEntry& a, const PrEntry& b) {
    if (a.score != b.score) return a.score > b.score;
    return !a.true_positive && b.true_positive;  // ties: false positives first
  });
  std::vector<double> precision, recall;
  std::size_t tp = 0;
  for (std::size_t i = 0; i < entries.size(); ++i) {
    tp += entries[i].true_positive ? 1 : 0;
    precision.push_back(static_cast<double>(tp) / static_cast<double>(i + 1));
    recall.push_back(static_cast<double>(tp) / static_cast<double>(ground_truths));
  }
  // Monotone envelope from the right, then the area of the step function in recall.
  for (std::size_t i = precision.size(); i-- > 1;) precision[i - 1] = std::max(precision[i - 1], precision[i]);
  double ap = 0.0, previous_recall = 0.0;
  for (std::size_t i = 0; i < recall.size(); ++i) {
    ap += (recall[i] - previous_recall) * precision[i];
    previous_recall = recall[i];
  }
  return ap;
}

namespace {

// Heading of a predicted trajectory at 2 Hz step s: forward difference at the
// first step, backward at the last, the mean direction of both in between.
double predicted_heading(const PredictedTrajectory& p, int s, int last) {
  const auto at = [&](int i) { return p.xy[static_cast<std::size_t>(i)]; };
  Eigen::Vector2d dir;
  if (s == 0) dir = at(1) - at(0);
  else if (s == last) dir = at(last) - at(last - 1);
  else dir = (at(s + 1) - at(s)).normalized() + (at(s) - at(s - 1)).normalized();
  return std::atan2(dir.y(), dir.x());
}

// Overlap of object `i`'s top prediction with the others of its scene at steps 0..p.
// Returns -1 when not evaluable.
int overlaps(const std::vector<ObjectPrediction>& objects, const std::vector<std::size_t>& scene, std::size_t i, int p,
             std::size_t top) {
  const ObjectPrediction& o = objects[i];
  const PredictedTrajectory& pred = o.predictions[top];
  for (int s = 0; s <= p; ++s) {
    const double heading = predicted_heading(pred, s, kPredictionSteps - 1);
    const std::size_t f = static_cast<std::size_t>(future_index_of(s));
    for (std::size_t j : scene) {
      if (j == i || !objects[j].current.valid || !objects[j].future[f].valid) continue;
      const GtState& other = objects[j].future[f];
      // Boxes farther apart than their half diagonals cannot touch: skip the SAT.
      const double reach = 0.5 * (std::hypot(o.length_m, o.width_m) + std::hypot(objects[j].length_m, objects[j].width_m));
      if ((pred.xy[static_cast<std::size_t>(s)] - other.xy).squaredNorm() >= reach * reach) continue;
      if (boxes_overlap(pred.xy[static_cast<std::size_t>(s)], heading, o.length_m, o.width_m, other.xy, other.heading_rad,
                        objects[j].length_m, objects[j].width_m)) {
        return 1;
      }
    }
  }
  return 0;
}

// An object's first 6 scores normalised to sum to 1 (uniform when they sum to
// 0), its speed scale and its trajectory bucket: what every horizon shares.
struct ScoredObject {
  std::size_t modes = 0;
  std::array<double, kMaxModes> score{};
  std::array<std::size_t, kMaxModes> by_score{};  // mode indices, highest score first
  double scale = 1.0;
  bool bucketed = false;
  TrajectoryBucket bucket{};
};

ScoredObject scored_object(const ObjectPrediction& obj, BucketRules rules) {
  ScoredObject o;
  o.modes = std::min<std::size_t>(obj.predictions.size(), kMaxModes);
  double total = 0.0;
  for (std::size_t m = 0; m < o.modes; ++m) total += obj.predictions[m].score;
  for (std::size_t m = 0; m < o.modes; ++m) {
    o.score[m] = total > 0.0 ? obj.predictions[m].score / total : 1.0 / static_cast<double>(o.modes);
    o.by_score[m] = m;
  }
  std::stable_sort(o.by_score.begin(), o.by_score.begin() + static_cast<std::ptrdiff_t>(o.modes),
                   [&](std::size_t x, std::size_t y) { return o.score[x] > o.score[y]; });
  o.scale = speed_scale(obj.current.velocity_mps.norm());
  o.bucketed = classify_trajectory(obj.current, obj.future, o.bucket, rules);
  // Right U-turns are scored with right turns (both versions).
  if (o.bucketed && o.bucket == TrajectoryBucket::right_u_turn) o.bucket = TrajectoryBucket::right_turn;
  return o;
}

// WOMD's mAP entries of one object at one horizon, by score: the first match
// is a true positive, later matches false positives (which soft mAP drops),
// non-matches false positives. `use(score, true_positive, later_match)`.
template <class Use>
void map_entries(const ObjectPrediction& obj, const ScoredObject& o, const Horizon& horizon, Use&& use) {
  const GtState& gt = obj.future[static_cast<std::size_t>(horizon.future_index())];
  bool found = false;
  for (std::size_t i = 0; i < o.modes; ++i) {
    const std::size_t m = o.by_score[i];
    const Eigen::Vector2d& end = obj.predictions[m].xy[static_cast<std::size_t>(horizon.prediction_step)];
    const bool match = is_match(end, gt, horizon.lateral_threshold_m, horizon.longitudinal_threshold_m, o.scale);
    use(o.score[m], match && !found, match && found);
    found |= match;
  }
}

}  // namespace

MetricCell MotionMetrics::class_mean(AgentClass c) const {
  const auto& row = cells[static_cast<std::size_t>(c)];
  MetricCell m;
  m.min_ade_m = mean_of(row, &MetricCell::min_ade_m, &MetricCell::ade_count);
  m.min_fde_m = mean_of(row, &MetricCell::min_fde_m, &MetricCell::fde_count);
  m.miss_rate = mean_of(row, &MetricCell::miss_rate, &MetricCell::mr_count);
  m.map = mean_of(row, &MetricCell::map, &MetricCell::mr_count);
  m.soft_map = mean_of(row, &MetricCell::soft_map, &MetricCell::mr_count);
  m.overlap_rate = mean_of(row, &MetricCell::overlap_rate, &MetricCell::overlap_count);
  m.top_mode_hit_rate = mean_of(row, &MetricCell::top_mode_hit_rate, &MetricCell::mr_count);
  m.top_mode_confidence = mean_of(row, &MetricCell::top_mode_confidence, &MetricCell::mr_count);
  m.top_mode_ece = mean_of(row, &MetricCell::top_mode_ece, &MetricCell::mr_count);
  for (const MetricCell& cell : row) {
    m.ade_count += cell.ade_count;
    m.fde_count += cell.fde_count;
    m.mr_count += cell.mr_count;
  }
  m.bucket_ap.fill(kNan);
  return m;
}

namespace {

// One (class, horizon) cell's sums over the objects scored.
struct Accumulator {
  double ade_sum = 0, fde_sum = 0, miss_sum = 0, overlap_sum = 0;
  std::size_t ade_n = 0, fde_n = 0, mr_n = 0, overlap_n = 0;
  std::array<std::vector<PrEntry>, kBucketCount> pr, soft_pr;
  std::array<std::size_t, kBucketCount> gt{};
  // The top mode's score and whether it matched, binned by score.
  std::array<std::size_t, kCalibrationBins> bin_n{};
  std::array<double, kCalibrationBins> bin_score{}, bin_hits{};
};

void add_top_mode(double score, bool hit, Accumulator& a) {
  const auto bin = static_cast<std::size_t>(std::clamp(static_cast<int>(score * kCalibrationBins), 0, kCalibrationBins - 1));
  ++a.bin_n[bin];
  a.bin_score[bin] += score;
  a.bin_hits[bin] += hit ? 1.0 : 0.0;
}

// Expected calibration error: the bins' |hit rate - mean score|, weighted by their share of objects.
void set_calibration(const Accumulator& a, MetricCell& cell) {
  double n = 0, hits = 0, score = 0, ece = 0;
  for (int b = 0; b < kCalibrationBins; ++b) {
    const auto bi = static_cast<std::size_t>(b);
    n += static_cast<double>(a.bin_n[bi]), hits += a.bin_hits[bi], score += a.bin_score[bi];
    ece += std::abs(a.bin_hits[bi] - a.bin_score[bi]);  // n_b |hits_b / n_b - score_b / n_b|
  }
  cell.top_mode_hit_rate = n > 0 ? hits / n : kNan;
  cell.top_mode_confidence = n > 0 ? score / n : kNan;
  cell.top_mode_ece = n > 0 ? ece / n : kNan;
}

// minADE over the 2 Hz steps 0..p with valid ground truth; infinity if none.
double min_ade_m(const ObjectPrediction& obj, std::size_t modes, const Horizon& horizon) {
  double best = std::numeric_limits<double>::infinity();
  for (std::size_t m = 0; m < modes; ++m) {
    double sum = 0.0;
    int n = 0;
    for (int p = 0; p <= horizon.prediction_step; ++p) {
      const GtState& gt = obj.future[static_cast<std::size_t>(future_index_of(p))];
      if (!gt.valid) continue;
      sum += (obj.predictions[m].xy[static_cast<std::size_t>(p)] - gt.xy).norm();
      ++n;
    }
    if (n > 0) best = std::min(best, sum / n);
  }
  return best;
}

// minFDE, miss rate and mAP at the horizon (they need its ground truth).
void add_endpoint_metrics(const ObjectPrediction& obj, const ScoredObject& o, const Horizon& horizon, Accumulator& a) {
  const GtState& gt = obj.future[static_cast<std::size_t>(horizon.future_index())];
  if (!gt.valid) return;
  double best_fde = std::numeric_limits<double>::infinity();
  bool matched = false;
  for (std::size_t m = 0; m < o.modes; ++m) {
    const Eigen::Vector2d& end = obj.predictions[m].xy[static_cast<std::size_t>(horizon.prediction_step)];
    best_fde = std::min(best_fde, (end - gt.xy).norm());
    matched |= is_match(end, gt, horizon.lateral_threshold_m, horizon.longitudinal_threshold_m, o.scale);
  }
  a.fde_sum += best_fde;
  ++a.fde_n;
  a.miss_sum += matched ? 0.0 : 1.0;
  ++a.mr_n;
  if (o.modes > 0) {
    const std::size_t top = o.by_score[0];
    const Eigen::Vector2d& end = obj.predictions[top].xy[static_cast<std::size_t>(horizon.prediction_step)];
    add_top_mode(o.score[top], is_match(end, gt, horizon.lateral_threshold_m, horizon.longitudinal_threshold_m, o.scale), a);
  }
  if (!o.bucketed) return;
  const auto b = static_cast<std::size_t>(o.bucket);
  map_entries(obj, o, horizon, [&](double score, bool true_positive, bool later_match) {
    a.pr[b].push_back({score, true_positive});
    if (!later_match) a.soft_pr[b].push_back({score, true_positive});
  });
  ++a.gt[b];
}

MetricCell cell_of(const Accumulator& a) {
  MetricCell cell;
  cell.ade_count = a.ade_n;
  cell.fde_count = a.fde_n;
  cell.mr_count = a.mr_n;
  cell.min_ade_m = a.ade_n > 0 ? a.ade_sum / static_cast<double>(a.ade_n) : kNan;
  cell.min_fde_m = a.fde_n > 0 ? a.fde_sum / static_cast<double>(a.fde_n) : kNan;
  cell.miss_rate = a.mr_n > 0 ? a.miss_sum / static_cast<double>(a.mr_n) : kNan;
  cell.overlap_count = a.overlap_n;
  cell.overlap_rate = a.overlap_n > 0 ? a.overlap_sum / static_cast<double>(a.overlap_n) : kNan;
  double map_sum = 0.0, soft_sum = 0.0;
  int buckets = 0;
  for (int b = 0; b < kBucketCount; ++b) {
    const auto bi = static_cast<std::size_t>(b);
    cell.bucket_count[bi] = a.gt[bi];
    cell.bucket_ap[bi] = average_precision(a.pr[bi], a.gt[bi]);
    if (a.gt[bi] == 0) continue;
    map_sum += cell.bucket_ap[bi];
    soft_sum += average_precision(a.soft_pr[bi], a.gt[bi]);
    ++buckets;
  }
  cell.map = buckets > 0 ? map_sum / buckets : kNan;
  cell.soft_map = buckets > 0 ? soft_sum / buckets : kNan;
  set_calibration(a, cell);
  return cell;
}

}  // namespace

MotionMetrics evaluate_motion(const std::vector<ObjectPrediction>& objects, const std::vector<std::size_t>* subset,
                              BucketRules rules) {
  std::array<std::array<Accumulator, 3>, 3> acc;
  std::map<std::int64_t, std::vector<std::size_t>> scenes;
  for (std::size_t i = 0; i < objects.size(); ++i) {
    if (objects[i].scene >= 0) scenes[objects[i].scene].push_back(i);
  }
  const std::size_t scored = subset != nullptr ? subset->size() : objects.size();
  for (std::size_t s = 0; s < scored; ++s) {
    const std::size_t index = subset != nullptr ? (*subset)[s] : s;
    const ObjectPrediction& obj = objects.at(index);
    if (!obj.current.valid) continue;
    const ScoredObject o = scored_object(obj, rules);
    if (o.modes == 0) continue;
    for (std::size_t h = 0; h < kHorizons.size(); ++h) {
      const Horizon& horizon = kHorizons[h];
      Accumulator& a = acc[static_cast<std::size_t>(obj.agent_class)][h];
      const double ade = min_ade_m(obj, o.modes, horizon);
      if (std::isfinite(ade)) {
        a.ade_sum += ade;
        ++a.ade_n;
      }
      if (obj.scene >= 0) {
        a.overlap_sum += overlaps(objects, scenes[obj.scene], index, horizon.prediction_step, o.by_score[0]);
        ++a.overlap_n;
      }
      add_endpoint_metrics(obj, o, horizon, a);
    }
  }
  MotionMetrics out;
  for (std::size_t c = 0; c < 3; ++c) {
    for (std::size_t h = 0; h < 3; ++h) out.cells[c][h] = cell_of(acc[c][h]);
  }
  return out;
}

ObjectMapEntries object_map_entries(const ObjectPrediction& obj, BucketRules rules) {
  ObjectMapEntries out;
  if (!obj.current.valid || obj.predictions.empty()) return out;
  const ScoredObject o = scored_object(obj, rules);
  if (!o.bucketed) return out;
  for (std::size_t h = 0; h < kHorizons.size(); ++h) {
    if (!obj.future[static_cast<std::size_t>(kHorizons[h].future_index())].valid) continue;
    out.bucket[h] = o.bucket;
    map_entries(obj, o, kHorizons[h], [&](double score, bool true_positive, bool) { out.entries[h].push_back({score, true_positive}); });
  }
  return out;
}

MapResampler::MapResampler(const std::vector<ObjectPrediction>& objects, const std::vector<std::uint32_t>& scene_of,
                           BucketRules rules) {
  if (scene_of.size() != objects.size()) {
    throw std::invalid_argument("MapResampler: " + std::to_string(scene_of.size()) + " scene indices for " +
                                std::to_string(objects.size()) + " objects");
  }
  for (std::size_t i = 0; i < objects.size(); ++i) {
    const ObjectMapEntries e = object_map_entries(objects[i], rules);
    for (std::size_t h = 0; h < kHorizons.size(); ++h) {
      if (!e.bucket[h]) continue;
      Bucket& b = buckets_[static_cast<std::size_t>(objects[i].agent_class)][h][static_cast<std::size_t>(*e.bucket[h])];
      for (const PrEntry& entry : e.entries[h]) b.entries.push_back({entry.score, scene_of[i], entry.true_positive});
      b.truths.push_back(scene_of[i]);
    }
  }
  for (auto& row : buckets_) {
    for (auto& cell : row) {
      for (Bucket& b : cell) {
        std::stable_sort(b.entries.begin(), b.entries.end(), [](const Entry& x, const Entry& y) {
          if (x.score != y.score) return x.score > y.score;
          return !x.true_positive && y.true_positive;  // ties: false positives first, as average_precision
        });
      }
    }
  }
}

// With w copies of an entry: the copies of a true positive raise the precision
// one after the other, so the envelope from the right over them is the one
// after the last copy (or later); false positives never top the envelope of
// the entries before them. So AP = sum over true positives of w / G times the
// highest precision at or after the end of their copies.
double MapResampler::weighted_ap(const Bucket& b, const std::vector<double>& w) {
  double truths = 0.0;
  for (std::uint32_t s : b.truths) truths += w[s];
  if (truths <= 0.0) return kNan;
  std::vector<std::pair<double, double>> tp;  // (weight, precision after its copies)
  double seen = 0.0, hits = 0.0;
  for (const Entry& e : b.entries) {
    const double weight = w[e.scene];
    if (weight <= 0.0) continue;
    seen += weight;
    if (!e.true_positive) continue;
    hits += weight;
    tp.emplace_back(weight, hits / seen);
  }
  double ap = 0.0, envelope = 0.0;
  for (std::size_t i = tp.size(); i-- > 0;) {
    envelope = std::max(envelope, tp[i].second);
    ap += tp[i].first * envelope;
  }
  return ap / truths;
}

std::array<std::array<double, 3>, 3> MapResampler::map(const std::vector<double>& scene_weight) const {
  std::array<std::array<double, 3>, 3> out{};
  for (std::size_t c = 0; c < 3; ++c) {
    for (std::size_t h = 0; h < 3; ++h) {
      double sum = 0.0;
      int n = 0;
      for (const Bucket& b : buckets_[c][h]) {
        const double ap = weighted_ap(b, scene_weight);
        if (std::isnan(ap)) continue;
        sum += ap;
        ++n;
      }
      out[c][h] = n > 0 ? sum / n : kNan;
    }
  }
  return out;
}

}  // namespace intentloop
