// Training: one scene per step, a cluster of its targets decoded against one
// shared encoding; AdamW with step decay and clipping; a checkpoint per epoch.
#include <array>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <fstream>
#include <functional>
#include <map>
#include <mutex>
#include <numeric>
#include <random>
#include <thread>
#include <utility>

#include "common/allocator.hpp"
#include "predictor/model/mtr.hpp"
#include "predictor/model/mtr_impl.hpp"
#include "common/parallel.hpp"

namespace intentloop {

namespace {

using Clock = std::chrono::steady_clock;
constexpr const char* kCheckpointName = "checkpoint.pt";

// Intention points per (scene, target), computed on first use: the same input
// gives the same points, and dynamic ones cost about a millisecond each.
class PointCache {
 public:
  PointCache(const std::vector<TrainingScene>& scenes, IntentMode mode) : scenes_(scenes), mode_(mode), points_(scenes.size()) {}
  const Eigen::Matrix2Xd& get(std::size_t scene, std::size_t target_slot) {
    auto& row = points_[scene];
    if (row.empty()) row.resize(scenes_[scene].scene.targets.size());
    auto& p = row[target_slot];
    if (p.cols() == 0) {
      const TrainingScene& s = scenes_[scene];
      p = s.generator->generate(s.scene.agents[s.scene.targets[target_slot]].current_pose(), mode_).points;
    }
    return p;
  }

 private:
  const std::vector<TrainingScene>& scenes_;
  IntentMode mode_;
  std::vector<std::vector<Eigen::Matrix2Xd>> points_;
};

// The step's targets: a random one and its nearest fellow targets (slots into scene.targets).
std::vector<std::size_t> target_cluster(const Scene& scene, std::size_t count, std::mt19937_64& rng) {
  const std::size_t n = scene.targets.size();
  const std::size_t seed = static_cast<std::size_t>(rng() % n);
  const Eigen::Vector2d centre = scene.agents[scene.targets[seed]].xy.back();
  std::vector<std::size_t> slots(n);
  std::iota(slots.begin(), slots.end(), 0);
  std::vector<double> d(n);
  for (std::size_t i = 0; i < n; ++i) d[i] = (scene.agents[scene.targets[i]].xy.back() - centre).squaredNorm();
  std::stable_sort(slots.begin(), slots.end(), [&](std::size_t a, std::size_t b) { return d[a] < d[b]; });
  slots.resize(std::min(count, n));
  std::sort(slots.begin(), slots.end());
  return slots;
}

// Fisher-Yates with the raw generator: the same order on every standard library.
std::vector<std::size_t> epoch_order(std::size_t n, int stride, std::uint64_t seed, int epoch) {
  std::vector<std::size_t> order;
  for (std::size_t i = 0; i < n; i += static_cast<std::size_t>(stride)) order.push_back(i);
  std::mt19937_64 rng(seed * 1000003u + static_cast<std::uint64_t>(epoch));
  for (std::size_t i = order.size(); i > 1; --i) std::swap(order[i - 1], order[rng() % i]);
  return order;
}

double learning_rate(const MtrTrainConfig& t, int epoch) {
  double lr = t.learning_rate;
  for (int e : t.decay_epochs) {
    if (epoch >= e) lr *= t.decay_factor;
  }
  return lr;
}

struct Progress {
  int epoch = 0;
  double best_map = -1.0;
  int best_epoch = -1;
};

void save_checkpoint(const MtrModel::Impl& model, torch::optim::AdamW& optimizer, const Progress& p, const std::filesystem::path& file) {
  torch::serialize::OutputArchive archive, opt;
  model.write(archive);
  optimizer.save(opt);
  archive.write("optimizer", opt);
  archive.write("epoch_done", torch::IValue(static_cast<std::int64_t>(p.epoch)));
  archive.write("best_map", torch::IValue(p.best_map));
  archive.write("best_epoch", torch::IValue(static_cast<std::int64_t>(p.best_epoch)));
  save_archive_atomically(archive, file);
}

Progress load_checkpoint(MtrModel::Impl& model, torch::optim::AdamW& optimizer, const std::filesystem::path& file) {
  torch::serialize::InputArchive archive, opt;
  archive.load_from(file.string());
  model.net->load(archive);
  archive.read("optimizer", opt);
  optimizer.load(opt);
  torch::IValue epoch, best, best_epoch;
  archive.read("epoch_done", epoch);
  archive.read("best_map", best);
  archive.read("best_epoch", best_epoch);
  return {static_cast<int>(epoch.toInt()), best.toDouble(), static_cast<int>(best_epoch.toInt())};
}

void append_line(const std::filesystem::path& file, const std::string& line) {
  std::ofstream out(file, std::ios::app);
  out << line << '\n';
}

// One long-lived helper thread for the second replica: a fresh thread per
// step would start with a cold allocator arena, which slows torch there 2-3x.
class HelperThread {
 public:
  HelperThread() : thread_([this] { loop(); }) {}
  ~HelperThread() {
    {
      std::lock_guard lock(mutex_);
      stop_ = true;
    }
    wake_.notify_all();
    thread_.join();
  }
  HelperThread(const HelperThread&) = delete;
  HelperThread& operator=(const HelperThread&) = delete;

  void start(std::function<void()> task) {
    {
      std::lock_guard lock(mutex_);
      task_ = std::move(task);
      done_ = false;
    }
    wake_.notify_all();
  }
  /// Waits for the task; rethrows what it threw.
  void wait() {
    std::unique_lock lock(mutex_);
    finished_.wait(lock, [&] { return done_; });
    if (failure_) std::rethrow_exception(std::exchange(failure_, nullptr));
  }

 private:
  void loop() {
    std::unique_lock lock(mutex_);
    for (;;) {
      wake_.wait(lock, [&] { return stop_ || task_; });
      if (stop_) return;
      std::function<void()> task = std::exchange(task_, nullptr);
      lock.unlock();
      std::exception_ptr failure;
      try {
        at::init_num_threads();  // this thread's OpenMP team size follows torch's current setting
        task();
      } catch (...) {
        failure = std::current_exception();
      }
      lock.lock();
      failure_ = failure;
      done_ = true;
      finished_.notify_all();
    }
  }

  std::mutex mutex_;
  std::condition_variable wake_, finished_;
  std::function<void()> task_;
  std::exception_ptr failure_;
  bool done_ = true, stop_ = false;
  std::thread thread_;
};

// A leaf of its own for one replica, on data both share: its gradient is that
// replica's part only, to be summed with the other's in a fixed order.
torch::Tensor own_leaf(const torch::Tensor& shared) { return shared.detach().requires_grad_(true); }

torch::Tensor grad_or_zeros(const torch::Tensor& leaf) { return leaf.grad().defined() ? leaf.grad() : torch::zeros_like(leaf); }

// Replica r's half of n rows: the first gets the odd one.
mtr::Rows half_of(std::int64_t n, int r) {
  const std::int64_t first = (n + 1) / 2;
  return r == 0 ? mtr::Rows{0, first} : mtr::Rows{first, n - first};
}

}  // namespace

namespace {

struct EpochStats {
  double loss = 0, reg = 0, vel = 0, cls = 0, dense = 0;
  std::size_t steps = 0, targets = 0;
  double inputs_s = 0, forward_s = 0, backward_s = 0;  // where a step's time goes
  double seconds = 0;                                  // the epoch's steps
  void add(const mtr::LossTerms& t, std::size_t n) {
    loss += t.total.item<double>();
    reg += t.reg.item<double>();
    vel += t.vel.item<double>();
    cls += t.cls.item<double>();
    dense += t.dense.item<double>();
    ++steps;
    targets += n;
  }
  std::string line() const {
    const double s = static_cast<double>(std::max<std::size_t>(steps, 1));
    char buf[160];
    std::snprintf(buf, sizeof buf, "loss %.2f (nll %.2f, vel %.2f, ce %.3f, dense %.2f)", loss / s, reg / s, vel / s, cls / s, dense / s);
    return buf;
  }
  std::string timing() const {
    const double total = std::max(inputs_s + forward_s + backward_s, 1e-9);
    char buf[120];
    std::snprintf(buf, sizeof buf, "inputs %.0f%%, forward %.0f%%, backward+step %.0f%%", 100 * inputs_s / total, 100 * forward_s / total,
                  100 * backward_s / total);
    return buf;
  }
};

class Trainer {
 public:
  Trainer(const std::vector<TrainingScene>& scenes, const MtrModel& model, const TrainOptions& o)
      : scenes_(scenes), model_(model), impl_(*model.impl()), o_(o), cfg_(o.config), points_(scenes, o.intents),
        optimizer_(impl_.net->parameters(), torch::optim::AdamWOptions(cfg_.train.learning_rate).weight_decay(cfg_.train.weight_decay)) {
    for (const TrainingScene& s : scenes) {
      const LaneGraph* g = &s.generator->graph();
      if (!maps_.contains(g)) maps_.emplace(g, MapPolylines(*g, cfg_.model));
    }
    if (o_.replicas < 0 || o_.replicas > 2) throw std::invalid_argument("train: replicas must be 0 (automatic), 1 or 2");
    if (o_.replicas == 2 || (o_.replicas == 0 && o_.threads >= 2)) {
      replica_ = mtr::Net(cfg_.model);
      helper_ = std::make_unique<HelperThread>();
    }
  }

  TrainSummary run() {
    TrainSummary summary;
    const std::filesystem::path checkpoint = o_.out_dir / kCheckpointName;
    if (std::filesystem::exists(checkpoint)) {
      progress_ = load_checkpoint(impl_, optimizer_, checkpoint);
      summary.resumed = true;
      std::fprintf(stderr, "train: resumed from %s after epoch %d\n", checkpoint.c_str(), progress_.epoch);
    }
    const auto start = Clock::now();
    std::size_t targets = 0;
    while (progress_.epoch < cfg_.train.epochs && !stalled()) {
      const EpochStats stats = epoch(progress_.epoch);
      targets += stats.targets;
      summary.epoch_target_samples_per_s.push_back(static_cast<double>(stats.targets) / std::max(stats.seconds, 1e-9));
      finish_epoch(stats);
      summary.epochs_done = progress_.epoch;
      const double minutes = std::chrono::duration<double>(Clock::now() - start).count() / 60.0;
      if (o_.max_minutes > 0 && minutes >= o_.max_minutes) {
        std::fprintf(stderr, "train: stopping after epoch %d, past the %.0f-minute budget\n", progress_.epoch, o_.max_minutes);
        break;
      }
      if (stalled()) break;
    }
    const double seconds = std::chrono::duration<double>(Clock::now() - start).count();
    summary.epochs_done = progress_.epoch;
    summary.best_epoch = progress_.best_epoch;
    summary.best_map = progress_.best_map;
    summary.target_samples_per_s = seconds > 0 ? static_cast<double>(targets) / seconds : 0.0;
    summary.first_step_loss = first_loss_;
    summary.last_step_loss = last_loss_;
    return summary;
  }

 private:
  EpochStats epoch(int e) {
    // With two replicas each runs on its own thread with half the torch threads.
    torch::set_num_threads(replica_ ? std::max(1, o_.threads / 2) : o_.threads);
    impl_.net->train();
    const double lr = learning_rate(cfg_.train, e);
    for (auto& group : optimizer_.param_groups()) static_cast<torch::optim::AdamWOptions&>(group.options()).lr(lr);
    const std::vector<std::size_t> order = epoch_order(scenes_.size(), cfg_.train.scene_stride, cfg_.train.seed, e);
    std::mt19937_64 rng(cfg_.train.seed * 7919u + static_cast<std::uint64_t>(e));
    EpochStats stats;
    tokens_ = 0;
    const auto start = Clock::now();
    auto last_report = start;
    for (std::size_t i = 0; i < order.size(); ++i) {
      step(order, i, rng, stats);
      const auto now = Clock::now();
      stats.seconds = std::chrono::duration<double>(now - start).count();
      if (o_.progress && (now - last_report > std::chrono::seconds(20) || i + 1 == order.size())) {
        last_report = now;
        const double rate = static_cast<double>(stats.targets) / std::max(stats.seconds, 1e-9);
        const double eta = stats.seconds / static_cast<double>(i + 1) * static_cast<double>(order.size() - i - 1);
        std::fprintf(stderr, "epoch %d/%d  step %zu/%zu  %s  %.0f targets/s (%s; %.0f tokens/step)  lr %.2g  epoch ETA %.0f s\n", e + 1,
                     cfg_.train.epochs, i + 1, order.size(), stats.line().c_str(), rate, stats.timing().c_str(),
                     tokens_ / static_cast<double>(std::max<std::size_t>(stats.steps, 1)), lr, eta);
      }
    }
    return stats;
  }

  // A step's inputs: the scene's batch for the target slots drawn for it.
  struct StepBatch {
    mtr::Batch batch;
    std::size_t targets = 0;
    double tokens = 0;
  };

  StepBatch step_batch(std::size_t scene_index, const std::vector<std::size_t>& slots) {
    const TrainingScene& ts = scenes_[scene_index];
    std::vector<std::size_t> targets;
    std::vector<const Eigen::Matrix2Xd*> points;
    for (std::size_t slot : slots) {
      targets.push_back(ts.scene.targets[slot]);
      points.push_back(&points_.get(scene_index, slot));
    }
    const SceneInputs inputs =
        build_scene_inputs(maps_.at(&ts.generator->graph()), ts.scene, targets, points, cfg_.model, /*crop=*/true, &ts.futures);
    return {mtr::to_batch(inputs), targets.size(), static_cast<double>(inputs.tokens())};
  }

  std::vector<std::size_t> draw_targets(std::size_t scene_index, std::mt19937_64& rng) const {
    return target_cluster(scenes_[scene_index].scene, static_cast<std::size_t>(cfg_.train.targets_per_step), rng);
  }

  // With two replicas the helper thread builds the next step's batch while this
  // one clips and applies the gradients (its targets are drawn here, in order).
  void build_ahead(const std::vector<std::size_t>& order, std::size_t next, std::mt19937_64& rng) {
    if (!replica_ || next >= order.size() || scenes_[order[next]].scene.targets.empty()) return;
    ahead_scene_ = order[next];
    helper_->start([this, scene = order[next], slots = draw_targets(order[next], rng)] { ahead_ = step_batch(scene, slots); });
  }

  void step(const std::vector<std::size_t>& order, std::size_t i, std::mt19937_64& rng, EpochStats& stats) {
    const std::size_t scene_index = order[i];
    if (scenes_[scene_index].scene.targets.empty()) return;
    const auto t0 = Clock::now();
    StepBatch in;
    if (ahead_scene_ == scene_index) {
      helper_->wait();
      in = std::exchange(ahead_, {});
      ahead_scene_ = kNone;
    } else {
      in = step_batch(scene_index, draw_targets(scene_index, rng));
    }
    const mtr::Batch& batch = in.batch;
    const auto t1 = Clock::now();
    mtr::LossTerms terms;
    if (replica_ && batch.agents >= 2 && batch.target_token.size(0) >= 2) {
      terms = replicated_forward_backward(batch);
    } else {
      const torch::Tensor positive = mtr::positive_queries(batch.intention_points, batch.target_future, batch.target_future_valid);
      terms = mtr::loss(impl_.net->forward(batch, positive), batch, cfg_.train);
      optimizer_.zero_grad();
      terms.total.backward();
    }
    const auto t2 = Clock::now();
    build_ahead(order, i + 1, rng);
    torch::nn::utils::clip_grad_norm_(impl_.net->parameters(), cfg_.train.grad_clip_norm);
    optimizer_.step();
    stats.inputs_s += std::chrono::duration<double>(t1 - t0).count();
    stats.forward_s += std::chrono::duration<double>(t2 - t1).count();
    stats.backward_s += std::chrono::duration<double>(Clock::now() - t2).count();
    tokens_ += in.tokens;
    stats.add(terms, in.targets);
    last_loss_ = terms.total.item<double>();
    if (std::isnan(first_loss_)) first_loss_ = last_loss_;
  }

  // What the two replicas of a step hand each other at their meetings. Each
  // slot is written once per step, by its own replica, before a meeting.
  struct SharedEncoding {
    std::array<torch::Tensor, 2> agent_tokens, map_tokens, agents;  // each replica's rows, detached
    std::vector<std::array<torch::Tensor, 2>> layer_rows;           // per encoder layer
    std::vector<std::array<torch::Tensor, 2>> tokens;               // per layer input and the output: each replica's own leaf
    std::array<torch::Tensor, 2> agents_leaf;
    explicit SharedEncoding(int layers) : layer_rows(static_cast<std::size_t>(layers)), tokens(static_cast<std::size_t>(layers) + 1) {}
  };

  static torch::Tensor joined(const std::array<torch::Tensor, 2>& rows) { return torch::cat({rows[0], rows[1]}, 0); }
  static torch::Tensor summed_grad(const std::array<torch::Tensor, 2>& leaves) { return grad_or_zeros(leaves[0]) + grad_or_zeros(leaves[1]); }

  // Two replicas share the step, one per thread (predictor/model/MODEL.md). Each
  // computes half of the rows of every encoder stage and meets the other to
  // join them into one encoding; each decodes half of the targets; backward,
  // they meet at every stage again to sum their gradients of its output. The
  // sums run in a fixed order, so this is the one-replica step up to rounding,
  // and the same every time.
  mtr::LossTerms replicated_forward_backward(const mtr::Batch& batch) {
    {
      torch::NoGradGuard no_grad;
      const auto from = impl_.net->parameters(), to = replica_->parameters();
      for (std::size_t i = 0; i < from.size(); ++i) to[i].copy_(from[i]);
    }
    optimizer_.zero_grad();
    replica_->zero_grad(/*set_to_none=*/true);
    SharedEncoding shared(cfg_.model.encoder_layers);
    std::array<mtr::LossTerms, 2> parts;
    std::array<std::exception_ptr, 2> failures;
    auto half = [&](int r) {
      try {
        parts[static_cast<std::size_t>(r)] = shared_encoding_half(r, batch, shared);
      } catch (...) {
        rendezvous_.break_off();
        throw;
      }
    };
    rendezvous_.reset();
    helper_->start([&] { half(1); });
    try {
      half(0);
    } catch (...) {
      failures[0] = std::current_exception();
    }
    try {
      helper_->wait();
    } catch (...) {
      failures[1] = std::current_exception();
    }
    if (const std::exception_ptr f = reported_failure(failures)) std::rethrow_exception(f);
    add_replica_gradients();
    mtr::LossTerms sum;
    sum.reg = parts[0].reg + parts[1].reg;
    sum.vel = parts[0].vel + parts[1].vel;
    sum.cls = parts[0].cls + parts[1].cls;
    sum.dense = parts[0].dense + parts[1].dense;
    sum.total = parts[0].total + parts[1].total;
    return sum;
  }

  // Replica r's half of a shared step; the returned terms are detached.
  mtr::LossTerms shared_encoding_half(int r, const mtr::Batch& b, SharedEncoding& x) {
    mtr::NetImpl& net = r == 0 ? *impl_.net : *replica_;
    const std::size_t me = static_cast<std::size_t>(r);
    const int layers = cfg_.model.encoder_layers;
    const mtr::Rows agents = half_of(b.agents, r), polylines = half_of(b.polylines, r), tokens = half_of(b.agents + b.polylines, r);
    // Forward, stage by stage.
    const auto [agent_tokens, map_tokens] = net.embed_tokens(b, agents, polylines);
    x.agent_tokens[me] = agent_tokens.detach();
    if (map_tokens.defined()) x.map_tokens[me] = map_tokens.detach();
    const torch::Tensor poses = net.neighbour_poses(b, tokens), poses_leaf = own_leaf(poses);
    rendezvous_.meet();
    std::vector<torch::Tensor> pieces = {x.agent_tokens[0], x.agent_tokens[1]};
    for (const torch::Tensor& m : x.map_tokens) {
      if (m.defined()) pieces.push_back(m);
    }
    x.tokens[0][me] = own_leaf(torch::cat(pieces, 0));
    std::vector<torch::Tensor> layer_out;
    for (int l = 0; l < layers; ++l) {
      const std::size_t k = static_cast<std::size_t>(l);
      layer_out.push_back(net.encoder_layer(l, x.tokens[k][me], b, poses_leaf, tokens));
      x.layer_rows[k][me] = layer_out.back().detach();
      rendezvous_.meet();
      x.tokens[k + 1][me] = own_leaf(joined(x.layer_rows[k]));
    }
    const auto [agent_features, dense] = net.dense_future(x.tokens.back()[me], b, agents);
    x.agents[me] = agent_features.detach();
    rendezvous_.meet();
    x.agents_leaf[me] = own_leaf(joined(x.agents));
    mtr::LossTerms t = decode_half(net, r, b, {x.tokens.back()[me], x.agents_leaf[me], {}});
    t.dense = mtr::dense_loss(dense, b, agents);
    const torch::Tensor dense_term = cfg_.train.weight_dense * t.dense;

    // Backward, stage by stage in reverse.
    t.total.backward();
    rendezvous_.meet();
    torch::autograd::backward({agent_features, dense_term}, {mtr::rows_of(summed_grad(x.agents_leaf), agents),
                                                             torch::ones_like(dense_term)});
    for (int l = layers - 1; l >= 0; --l) {
      rendezvous_.meet();
      const torch::Tensor g = summed_grad(x.tokens[static_cast<std::size_t>(l) + 1]);
      torch::autograd::backward({layer_out[static_cast<std::size_t>(l)]}, {mtr::rows_of(g, tokens)});
    }
    rendezvous_.meet();
    const torch::Tensor g = summed_grad(x.tokens[0]);
    std::vector<torch::Tensor> ends = {agent_tokens}, grads = {mtr::rows_of(g, agents)};
    if (map_tokens.defined()) {
      ends.push_back(map_tokens);
      grads.push_back(mtr::rows_of(g, {b.agents + polylines.begin, polylines.count}));  // polylines follow the agents
    }
    if (layers > 0) {
      ends.push_back(poses);
      grads.push_back(grad_or_zeros(poses_leaf));
    }
    torch::autograd::backward(ends, grads);
    t.total = t.total.detach() + dense_term.detach();
    return t;
  }

  // Replica r's half of the step's targets against the shared encoding: the
  // target terms of the loss, each weighted by its share of the targets.
  mtr::LossTerms decode_half(mtr::NetImpl& net, int r, const mtr::Batch& b, const mtr::Encoding& e) {
    const std::int64_t T = b.target_token.size(0);
    const mtr::Rows targets = half_of(T, r);
    const mtr::Batch slice = mtr::target_slice(b, targets.begin, targets.count);
    const torch::Tensor positive = mtr::positive_queries(slice.intention_points, slice.target_future, slice.target_future_valid);
    const mtr::Output out = net.decode(e, b, targets.begin, targets.count, positive);
    return mtr::loss(out, slice, cfg_.train, static_cast<double>(targets.count) / static_cast<double>(T));
  }

  void add_replica_gradients() {
    const auto primary = impl_.net->parameters(), copy = replica_->parameters();
    for (std::size_t i = 0; i < primary.size(); ++i) {
      const torch::Tensor& g = copy[i].grad();
      if (!g.defined()) continue;
      if (primary[i].grad().defined()) primary[i].mutable_grad().add_(g);
      else primary[i].mutable_grad() = g.clone();
    }
  }

  // The failure to report: a thread's own rather than the other's broken meeting.
  static std::exception_ptr reported_failure(const std::array<std::exception_ptr, 2>& failures) {
    auto broken_off = [](const std::exception_ptr& f) {
      try {
        std::rethrow_exception(f);
      } catch (const Rendezvous::Broken&) {
        return true;
      } catch (...) {
        return false;
      }
    };
    for (const std::exception_ptr& f : failures) {
      if (f && !broken_off(f)) return f;
    }
    return failures[0] ? failures[0] : failures[1];
  }

  // Early stopping: `patience` epochs have passed since the best validation mAP.
  bool stalled() const {
    const int patience = cfg_.train.patience;
    if (patience <= 0 || !o_.validate || progress_.best_epoch < 0 || progress_.epoch - progress_.best_epoch < patience) return false;
    std::fprintf(stderr, "train: stopping after epoch %d, %d epochs without a better validation mAP than epoch %d's\n", progress_.epoch,
                 patience, progress_.best_epoch);
    return true;
  }

  void finish_epoch(const EpochStats& stats) {
    const int e = progress_.epoch;
    model_.save(o_.out_dir / "last.pt");
    ValidationResult v;
    if (o_.validate) {
      v = o_.validate(model_);
      impl_.net->train();
    } else {
      v.map = static_cast<double>(e);  // without validation the newest epoch counts as the best
    }
    if (v.map > progress_.best_map) {
      progress_.best_map = v.map;
      progress_.best_epoch = e + 1;
      model_.save(o_.out_dir / kModelFileName);
    }
    progress_.epoch = e + 1;
    char head[128];
    std::snprintf(head, sizeof head, "{\"epoch\": %d, \"targets\": %zu, \"steps\": %zu, ", e + 1, stats.targets, stats.steps);
    const double s = static_cast<double>(std::max<std::size_t>(stats.steps, 1));
    char losses[256];
    std::snprintf(losses, sizeof losses, "\"loss\": %.6g, \"nll\": %.6g, \"vel\": %.6g, \"ce\": %.6g, \"dense\": %.6g, \"best_epoch\": %d",
                  stats.loss / s, stats.reg / s, stats.vel / s, stats.cls / s, stats.dense / s, progress_.best_epoch);
    append_line(o_.out_dir / "train_log.jsonl",
                std::string(head) + losses + (v.json.empty() ? "" : ", \"validation\": " + v.json) + "}");
    std::fprintf(stderr, "epoch %d done: %s%s%s (best: epoch %d)\n", e + 1, stats.line().c_str(), v.summary.empty() ? "" : "; ",
                 v.summary.c_str(), progress_.best_epoch);
    save_checkpoint(impl_, optimizer_, progress_, o_.out_dir / kCheckpointName);
  }

  const std::vector<TrainingScene>& scenes_;
  MtrModel model_;
  MtrModel::Impl& impl_;
  const TrainOptions& o_;
  const MtrConfig& cfg_;
  PointCache points_;
  torch::optim::AdamW optimizer_;
  std::map<const LaneGraph*, MapPolylines> maps_;
  Progress progress_;
  double tokens_ = 0;
  double first_loss_ = NAN, last_loss_ = NAN;
  mtr::Net replica_{nullptr};  // with two or more threads: the second half of each step's rows and targets
  static constexpr std::size_t kNone = static_cast<std::size_t>(-1);
  std::size_t ahead_scene_ = kNone;  // the scene whose batch the helper is building
  StepBatch ahead_;
  std::unique_ptr<HelperThread> helper_;  // after what its tasks use: destroyed (joined) first
  Rendezvous rendezvous_;
};

}  // namespace

TrainSummary train_mtr_in_library(const std::vector<TrainingScene>& scenes, const MtrModel& initial, const TrainOptions& options) {
  keep_freed_memory();
  share_one_malloc_arena();  // in effect only if no thread has allocated yet: callers that start threads call it first
  if (scenes.empty()) throw std::invalid_argument("train: no training scenes");
  std::filesystem::create_directories(options.out_dir);
  return Trainer(scenes, initial, options).run();
}

}  // namespace intentloop
