#include "sim/run_sampler.hpp"

#include <algorithm>
#include <chrono>
#include <stdexcept>
#include <utility>

#include "sim/safety_checks.hpp"

namespace intentloop {
namespace {

// Frames the simulation may run ahead of the sampler: a few seconds of
// simulated time, a few megabytes; a slow disk then throttles the simulation
// rather than filling memory.
constexpr std::size_t kMaxQueuedFrames = 64;

const ViolationLabel* find_label(const std::vector<AgentViolationLabel>& labels, const std::string& agent) {
  const auto it = std::lower_bound(labels.begin(), labels.end(), agent,
                                   [](const AgentViolationLabel& l, const std::string& a) { return l.agent < a; });
  return it != labels.end() && it->agent == agent ? &it->label : nullptr;
}

// The signalled connections, in the net's order, with no states yet.
RunSamples with_signal_links(const SumoNet& net) {
  RunSamples out;
  for (const SumoConnection& c : net.connections) {
    if (c.traffic_light.empty() || c.link_index < 0) continue;
    out.signals.links.push_back({net.graph.lane(c.from).id, net.graph.lane(c.to).id, c.traffic_light, c.link_index});
  }
  return out;
}

}  // namespace

RunSampler::RunSampler(const SumoNet& net, DatasetWriter& writer, DeviationLabeller& deviations, const TrackStoreParams& store,
                       std::uint16_t run, std::string context)
    : net_(net),
      writer_(writer),
      deviations_(deviations),
      run_(run),
      context_(std::move(context)),
      schedule_(store),
      store_(store),
      out_(with_signal_links(net)),
      worker_([this] { this->run(); }) {}

RunSampler::~RunSampler() {
  {
    // Not finished: the recording failed, and what is queued will not be written.
    std::lock_guard lock(mutex_);
    queue_.clear();
  }
  stop();
}

double RunSampler::push(Frame frame, std::vector<AgentViolationLabel> labels) {
  const auto start = std::chrono::steady_clock::now();
  std::unique_lock lock(mutex_);
  space_.wait(lock, [&] { return queue_.size() < kMaxQueuedFrames || error_; });
  if (error_) std::rethrow_exception(error_);
  queue_.push_back({std::move(frame), std::move(labels)});
  ready_.notify_one();
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

std::size_t RunSampler::samples() const {
  std::lock_guard lock(mutex_);
  return out_.samples;
}

RunSamples RunSampler::finish() {
  stop();
  if (error_) std::rethrow_exception(error_);
  return std::move(out_);
}

void RunSampler::run() {
  for (;;) {
    Job job;
    {
      std::unique_lock lock(mutex_);
      ready_.wait(lock, [&] { return !queue_.empty() || done_; });
      if (queue_.empty()) return;
      job = std::move(queue_.front());
      queue_.pop_front();
      space_.notify_all();
    }
    try {
      handle(job);
    } catch (...) {
      std::lock_guard lock(mutex_);
      error_ = std::current_exception();
      queue_.clear();
      space_.notify_all();
      return;
    }
  }
}

void RunSampler::handle(Job& job) {
  const auto start = std::chrono::steady_clock::now();
  const Frame& frame = job.frame;
  try {
    store_.push(frame);
  } catch (const std::invalid_argument& e) {
    throw std::runtime_error(context_ + ": " + e.what());
  }
  if (store_.is_sample_step(frame.step)) {
    out_.signals.times_s.push_back(frame.time_s);
    for (const auto& link : out_.signals.links) {
      out_.signals.states.push_back(link_state(frame.signals, link.traffic_light, link.link_index));
    }
  }
  std::vector<Sample> ready = store_.take_ready();
  for (Sample& s : ready) {
    if (const ViolationLabel* label = find_label(job.labels, s.agent_id)) {
      s.violation = label->type;
      s.violation_phase = label->phase;
      s.violation_start_s = label->start_s;
    }
    ++out_.samples_by_violation[std::string(to_string(s.violation))];
    ++out_.samples_by_class[static_cast<std::size_t>(s.agent_class)];
  }
  for (const SafetyEvent& e : check_safety(frame, net_.graph)) {
    out_.events.push_back({e.time_s, to_string(e.type), e.agent, e.other});
    ++out_.events_by_type[to_string(e.type)];
  }
  if (!ready.empty()) {
    deviations_.label(net_.graph, ready);
    writer_.write(ready, run_);
  }
  std::lock_guard lock(mutex_);
  out_.samples += ready.size();
  out_.busy_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

void RunSampler::stop() {
  {
    std::lock_guard lock(mutex_);
    done_ = true;
    ready_.notify_all();
  }
  if (worker_.joinable()) worker_.join();
}

}  // namespace intentloop
