#include "predictor/intents/kmeans.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>
#include <stdexcept>
#include <string>

#include "common/math_util.hpp"

namespace intentloop {
namespace {

// xoshiro256** seeded through splitmix64: the same stream on every platform,
// unlike the distributions of <random>.
class Rng {
 public:
  explicit Rng(std::uint64_t seed) {
    for (auto& s : state_) {
      s = splitmix64(seed);
      seed += 0x9e3779b97f4a7c15ULL;
    }
  }
  /// Uniform in [0, 1).
  double uniform() { return static_cast<double>(next() >> 11) * 0x1.0p-53; }

 private:
  static std::uint64_t rotl(std::uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
  std::uint64_t next() {
    const std::uint64_t result = rotl(state_[1] * 5, 7) * 9;
    const std::uint64_t t = state_[1] << 17;
    state_[2] ^= state_[0];
    state_[3] ^= state_[1];
    state_[1] ^= state_[2];
    state_[0] ^= state_[3];
    state_[2] ^= t;
    state_[3] = rotl(state_[3], 45);
    return result;
  }
  std::uint64_t state_[4];
};

// Points as separate coordinate arrays, so the hot loops vectorise.
struct Points {
  std::vector<double> x, y, w;
  std::size_t size() const { return x.size(); }
};

inline double sq_dist(double ax, double ay, double bx, double by) {
  const double dx = ax - bx, dy = ay - by;
  return dx * dx + dy * dy;
}

// Index of the first element whose running sum exceeds `target`.
std::size_t sample_index(const std::vector<double>& weight, double target) {
  double running = 0.0;
  std::size_t last_positive = 0;
  for (std::size_t i = 0; i < weight.size(); ++i) {
    if (weight[i] <= 0.0) continue;
    running += weight[i];
    last_positive = i;
    if (running > target) return i;
  }
  return last_positive;  // rounding left target at the very end
}

// Greedy k-means++ (Arthur & Vassilvitskii, with scikit-learn's local trials).
// Returns the chosen centres; fewer than k when the points run out of distinct
// positions (the potential drops to zero).
std::vector<std::size_t> seed_plus_plus(const Points& p, int k, int trials, Rng& rng) {
  const std::size_t n = p.size();
  std::vector<std::size_t> chosen;
  chosen.reserve(static_cast<std::size_t>(k));
  const double total_weight = std::accumulate(p.w.begin(), p.w.end(), 0.0);
  chosen.push_back(sample_index(p.w, rng.uniform() * total_weight));

  std::vector<double> closest(n), contribution(n), candidate_closest(n), best_closest(n);
  double potential = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    closest[i] = sq_dist(p.x[i], p.y[i], p.x[chosen[0]], p.y[chosen[0]]);
    contribution[i] = p.w[i] * closest[i];
    potential += contribution[i];
  }
  while (static_cast<int>(chosen.size()) < k) {
    if (!(potential > 0.0)) break;  // every weighted point sits on a centre
    double best_potential = std::numeric_limits<double>::infinity();
    std::size_t best = 0;
    for (int t = 0; t < trials; ++t) {
      const std::size_t c = sample_index(contribution, rng.uniform() * potential);
      const double cx = p.x[c], cy = p.y[c];
      double pot = 0.0;
      for (std::size_t i = 0; i < n; ++i) {
        const double d = std::min(closest[i], sq_dist(p.x[i], p.y[i], cx, cy));
        candidate_closest[i] = d;
        pot += p.w[i] * d;
      }
      if (pot < best_potential) {
        best_potential = pot;
        best = c;
        best_closest.swap(candidate_closest);
      }
    }
    chosen.push_back(best);
    closest.swap(best_closest);
    potential = 0.0;
    for (std::size_t i = 0; i < n; ++i) {
      contribution[i] = p.w[i] * closest[i];
      potential += contribution[i];
    }
  }
  return chosen;
}

// Nearest and second-nearest centre of point i (squared distances). Ties go to
// the lower centre index.
inline void nearest_two(const Points& p, std::size_t i, const std::vector<double>& cx, const std::vector<double>& cy,
                        int& best, double& d1, double& d2) {
  best = 0;
  d1 = std::numeric_limits<double>::infinity();
  d2 = d1;
  const double px = p.x[i], py = p.y[i];
  for (std::size_t j = 0; j < cx.size(); ++j) {
    const double d = sq_dist(px, py, cx[j], cy[j]);
    if (d < d1) {
      d2 = d1;
      d1 = d;
      best = static_cast<int>(j);
    } else if (d < d2) {
      d2 = d;
    }
  }
}

struct ClusterState {
  std::vector<double> cx, cy;            // centres
  std::vector<double> sx, sy, sw;        // weighted sums of the members
  std::vector<int> assignment;
};

void move_member(const Points& p, ClusterState& s, std::size_t i, int to) {
  const auto from = static_cast<std::size_t>(s.assignment[i]);
  const auto dest = static_cast<std::size_t>(to);
  s.sx[from] -= p.w[i] * p.x[i];
  s.sy[from] -= p.w[i] * p.y[i];
  s.sw[from] -= p.w[i];
  s.sx[dest] += p.w[i] * p.x[i];
  s.sy[dest] += p.w[i] * p.y[i];
  s.sw[dest] += p.w[i];
  s.assignment[i] = to;
}

// Moves centres to the weighted means of their members. An empty cluster takes
// the point with the largest weighted squared distance to its own centre.
// Returns how far each centre moved; sets `reseeded` when a cluster was empty.
std::vector<double> update_centres(const Points& p, ClusterState& s, bool& reseeded) {
  const std::size_t k = s.cx.size();
  std::vector<double> moved(k, 0.0);
  reseeded = false;
  for (std::size_t j = 0; j < k; ++j) {
    if (s.sw[j] > 0.0) continue;
    std::size_t far = 0;
    double far_d = -1.0;
    for (std::size_t i = 0; i < p.size(); ++i) {
      const auto a = static_cast<std::size_t>(s.assignment[i]);
      // A zero-weight point cannot fill a cluster, and taking the last weight of
      // a cluster would only move the hole.
      if (p.w[i] <= 0.0 || s.sw[a] <= p.w[i]) continue;
      const double d = p.w[i] * sq_dist(p.x[i], p.y[i], s.cx[a], s.cy[a]);
      if (d > far_d) {
        far_d = d;
        far = i;
      }
    }
    if (far_d < 0.0) continue;  // no point can move; keep the centre where it is
    move_member(p, s, far, static_cast<int>(j));
    reseeded = true;
  }
  for (std::size_t j = 0; j < k; ++j) {
    if (s.sw[j] <= 0.0) continue;
    const double nx = s.sx[j] / s.sw[j], ny = s.sy[j] / s.sw[j];
    moved[j] = std::sqrt(sq_dist(nx, ny, s.cx[j], s.cy[j]));
    s.cx[j] = nx;
    s.cy[j] = ny;
  }
  return moved;
}

void recompute_sums(const Points& p, ClusterState& s) {
  std::fill(s.sx.begin(), s.sx.end(), 0.0);
  std::fill(s.sy.begin(), s.sy.end(), 0.0);
  std::fill(s.sw.begin(), s.sw.end(), 0.0);
  for (std::size_t i = 0; i < p.size(); ++i) {
    const auto a = static_cast<std::size_t>(s.assignment[i]);
    s.sx[a] += p.w[i] * p.x[i];
    s.sy[a] += p.w[i] * p.y[i];
    s.sw[a] += p.w[i];
  }
}

void run_lloyd(const Points& p, ClusterState& s, const KMeansParams& params, KMeansResult& r) {
  const std::size_t n = p.size();
  for (r.iterations = 1; r.iterations <= params.max_iterations; ++r.iterations) {
    bool changed = false;
    for (std::size_t i = 0; i < n; ++i) {
      int best = 0;
      double d1 = 0, d2 = 0;
      nearest_two(p, i, s.cx, s.cy, best, d1, d2);
      if (best != s.assignment[i]) {
        s.assignment[i] = best;
        changed = true;
      }
    }
    recompute_sums(p, s);
    bool reseeded = false;
    update_centres(p, s, reseeded);
    if (!changed && !reseeded && r.iterations > 1) {
      r.converged = true;
      break;
    }
  }
  r.iterations = std::min(r.iterations, params.max_iterations);
}

// Hamerly (2010): one upper bound to the assigned centre and one lower bound to
// every other centre per point; a point is rescanned only when the bounds no
// longer prove its assignment. Bounds are kept as distances, not squares.
void run_hamerly(const Points& p, ClusterState& s, const KMeansParams& params, KMeansResult& r) {
  const std::size_t n = p.size();
  const std::size_t k = s.cx.size();
  std::vector<double> upper(n), lower(n), half_gap(k);
  for (std::size_t i = 0; i < n; ++i) {
    int best = 0;
    double d1 = 0, d2 = 0;
    nearest_two(p, i, s.cx, s.cy, best, d1, d2);
    s.assignment[i] = best;
    upper[i] = std::sqrt(d1);
    lower[i] = std::sqrt(d2);
  }
  recompute_sums(p, s);
  r.iterations = 1;
  while (r.iterations < params.max_iterations) {
    bool reseeded = false;
    const std::vector<double> moved = update_centres(p, s, reseeded);
    if (reseeded) {
      // Reassignments outside the bounds' knowledge: make every point rescan.
      for (std::size_t i = 0; i < n; ++i) {
        upper[i] = std::numeric_limits<double>::infinity();
        lower[i] = 0.0;
      }
    } else {
      std::size_t far = 0;
      double max1 = 0.0, max2 = 0.0;
      for (std::size_t j = 0; j < k; ++j) {
        if (moved[j] > max1) {
          max2 = max1;
          max1 = moved[j];
          far = j;
        } else if (moved[j] > max2) {
          max2 = moved[j];
        }
      }
      for (std::size_t i = 0; i < n; ++i) {
        const auto a = static_cast<std::size_t>(s.assignment[i]);
        upper[i] += moved[a];
        lower[i] -= a == far ? max2 : max1;
      }
    }
    for (std::size_t j = 0; j < k; ++j) {
      double nearest = std::numeric_limits<double>::infinity();
      for (std::size_t m = 0; m < k; ++m) {
        if (m != j) nearest = std::min(nearest, sq_dist(s.cx[j], s.cy[j], s.cx[m], s.cy[m]));
      }
      half_gap[j] = 0.5 * std::sqrt(nearest);
    }
    ++r.iterations;
    bool changed = false;
    for (std::size_t i = 0; i < n; ++i) {
      const auto a = static_cast<std::size_t>(s.assignment[i]);
      const double bound = std::max(half_gap[a], lower[i]);
      if (upper[i] <= bound) continue;
      upper[i] = std::sqrt(sq_dist(p.x[i], p.y[i], s.cx[a], s.cy[a]));
      if (upper[i] <= bound) continue;
      int best = 0;
      double d1 = 0, d2 = 0;
      nearest_two(p, i, s.cx, s.cy, best, d1, d2);
      // Keep the current centre on an exact tie, as the bounds would.
      if (best != s.assignment[i] && d1 < sq_dist(p.x[i], p.y[i], s.cx[a], s.cy[a])) {
        move_member(p, s, i, best);
        changed = true;
      }
      upper[i] = std::sqrt(d1);
      lower[i] = std::sqrt(d2);
    }
    if (!changed && !reseeded) {
      r.converged = true;
      break;
    }
  }
  if (!r.converged) {
    bool reseeded = false;
    update_centres(p, s, reseeded);
  }
}

}  // namespace

double kmeans_inertia(const Eigen::Matrix2Xd& points, const std::vector<double>& weights, const Eigen::Matrix2Xd& centres) {
  double total = 0.0;
  for (Eigen::Index i = 0; i < points.cols(); ++i) {
    const double w = weights.empty() ? 1.0 : weights[static_cast<std::size_t>(i)];
    total += w * (centres.colwise() - points.col(i)).colwise().squaredNorm().minCoeff();
  }
  return total;
}

namespace {

void check_input(const Eigen::Matrix2Xd& points, const std::vector<double>& weights, const KMeansParams& params) {
  if (params.k < 1) throw std::invalid_argument("kmeans: k must be at least 1, got " + std::to_string(params.k));
  if (points.cols() == 0) throw std::invalid_argument("kmeans: no points to cluster");
  if (!weights.empty() && weights.size() != static_cast<std::size_t>(points.cols())) {
    throw std::invalid_argument("kmeans: " + std::to_string(weights.size()) + " weights for " +
                                std::to_string(points.cols()) + " points");
  }
  if (!points.allFinite()) throw std::invalid_argument("kmeans: points have non-finite coordinates");
  if (params.max_iterations < 1) throw std::invalid_argument("kmeans: max_iterations must be at least 1");
}

// The points as separate coordinate arrays, with their weights (all 1 if none).
Points points_of(const Eigen::Matrix2Xd& points, const std::vector<double>& weights) {
  Points p;
  const auto n = static_cast<std::size_t>(points.cols());
  p.x.resize(n);
  p.y.resize(n);
  p.w = weights.empty() ? std::vector<double>(n, 1.0) : weights;
  double total_weight = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    p.x[i] = points(0, static_cast<Eigen::Index>(i));
    p.y[i] = points(1, static_cast<Eigen::Index>(i));
    if (!(p.w[i] >= 0.0) || !std::isfinite(p.w[i])) {
      throw std::invalid_argument("kmeans: weight " + std::to_string(i) + " is not a finite non-negative number");
    }
    total_weight += p.w[i];
  }
  if (!(total_weight > 0.0)) throw std::invalid_argument("kmeans: all weights are zero");
  return p;
}

// Fewer distinct points than k: the distinct points are the optimum; pad by
// repeating them, heaviest first, so the decoder still gets k queries.
void pad_distinct_points(const Points& p, const std::vector<std::size_t>& seeds, std::size_t k, KMeansResult& r) {
  const std::size_t n = p.x.size();
  r.padded = true;
  r.converged = true;
  r.distinct_points = seeds.size();
  std::vector<double> mass(seeds.size(), 0.0);
  for (std::size_t i = 0; i < n; ++i) {
    std::size_t best = 0;
    double best_d = std::numeric_limits<double>::infinity();
    for (std::size_t j = 0; j < seeds.size(); ++j) {
      const double d = sq_dist(p.x[i], p.y[i], p.x[seeds[j]], p.y[seeds[j]]);
      if (d < best_d) {
        best_d = d;
        best = j;
      }
    }
    r.assignment[i] = static_cast<int>(best);
    mass[best] += p.w[i];
  }
  std::vector<std::size_t> order(seeds.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return mass[a] > mass[b]; });
  for (std::size_t j = 0; j < k; ++j) {
    const std::size_t src = j < seeds.size() ? j : order[(j - seeds.size()) % order.size()];
    r.centres(0, static_cast<Eigen::Index>(j)) = p.x[seeds[src]];
    r.centres(1, static_cast<Eigen::Index>(j)) = p.y[seeds[src]];
  }
}

// Lloyd's or Hamerly's iterations from the k-means++ seeds.
void iterate(const Points& p, const std::vector<std::size_t>& seeds, std::size_t k, const KMeansParams& params, KMeansResult& r) {
  const std::size_t n = p.x.size();
  ClusterState s;
  s.cx.resize(k);
  s.cy.resize(k);
  for (std::size_t j = 0; j < k; ++j) {
    s.cx[j] = p.x[seeds[j]];
    s.cy[j] = p.y[seeds[j]];
  }
  s.sx.assign(k, 0.0);
  s.sy.assign(k, 0.0);
  s.sw.assign(k, 0.0);
  s.assignment.assign(n, 0);
  if (params.algorithm == KMeansAlgorithm::lloyd) run_lloyd(p, s, params, r);
  else run_hamerly(p, s, params, r);
  r.distinct_points = k;
  r.assignment = std::move(s.assignment);
  for (std::size_t j = 0; j < k; ++j) {
    r.centres(0, static_cast<Eigen::Index>(j)) = s.cx[j];
    r.centres(1, static_cast<Eigen::Index>(j)) = s.cy[j];
  }
  r.inertia = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    const auto a = static_cast<std::size_t>(r.assignment[i]);
    r.inertia += p.w[i] * sq_dist(p.x[i], p.y[i], s.cx[a], s.cy[a]);
  }
}

}  // namespace

KMeansResult kmeans(const Eigen::Matrix2Xd& points, const std::vector<double>& weights, const KMeansParams& params) {
  check_input(points, weights, params);
  const Points p = points_of(points, weights);
  const int trials = params.local_trials > 0 ? params.local_trials
                                             : 2 + static_cast<int>(std::floor(std::log(static_cast<double>(params.k))));
  Rng rng(params.seed);
  const std::vector<std::size_t> seeds = seed_plus_plus(p, params.k, trials, rng);
  const std::size_t k = static_cast<std::size_t>(params.k);
  KMeansResult r;
  r.centres.resize(2, params.k);
  r.assignment.assign(p.x.size(), 0);
  if (seeds.size() < k) {
    pad_distinct_points(p, seeds, k, r);
    r.inertia = kmeans_inertia(points, weights, r.centres);
  } else {
    iterate(p, seeds, k, params, r);
  }
  return r;
}

}  // namespace intentloop
