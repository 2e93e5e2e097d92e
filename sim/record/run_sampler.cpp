#include "sim/record/run_sampler.hpp"

#include <algorithm>
#include <chrono>
#include <stdexcept>
#include <utility>

#include "sim/record/safety_checks.hpp"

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

RunSampler::RunSampler(const SumoNet& net, DatasetWriter& writer, DeviationLabeller& deviations, const SampleCutterParams& store,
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

double RunSampler::push(Frame frame, std::vector<AgentViolationLabel> labels, std::shared_ptr<const Violators> violators) {
  const auto start = std::chrono::steady_clock::now();
  std::unique_lock lock(mutex_);
  space_.wait(lock, [&] { return queue_.size() < kMaxQueuedFrames || error_; });
  if (error_) std::rethrow_exception(error_);
  queue_.push_back({std::move(frame), std::move(labels), std::move(violators)});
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
  // This frame's events first: it is the last step of the windows it completes.
  check_frame(job);
  std::vector<Sample> ready = store_.take_ready();
  for (Sample& s : ready) {
    if (const ViolationLabel* label = find_label(job.labels, s.agent_id)) {
      s.violation = label->type;
      s.violation_phase = label->phase;
      s.violation_start_s = label->start_s;
    }
    s.sumo_contact = sumo_contact(s);
    ++out_.samples_by_violation[std::string(to_string(s.violation))];
    ++out_.samples_by_class[static_cast<std::size_t>(s.agent_class)];
  }
  if (!ready.empty()) {
    deviations_.label(net_.graph, ready);
    writer_.write(ready, run_);
  }
  std::lock_guard lock(mutex_);
  out_.samples += ready.size();
  out_.busy_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
}

void RunSampler::check_frame(const Job& job) {
  auto violator = [&](const std::string& id) {
    return job.violators && std::binary_search(job.violators->begin(), job.violators->end(), id);
  };
  for (const SafetyEvent& e : check_safety(job.frame, net_.graph)) {
    const bool injected = violator(e.agent) || (!e.other.empty() && violator(e.other));
    out_.events.push_back({e.time_s, to_string(e.type), e.agent, e.other, injected ? "violation" : "sumo"});
    ++out_.events_by_type[to_string(e.type)];
    if (e.type != SafetyEventType::collision || injected) continue;
    sumo_collisions_s_[e.agent].push_back(e.time_s);
    sumo_collisions_s_[e.other].push_back(e.time_s);
  }
}

bool RunSampler::sumo_contact(const Sample& s) const {
  const auto it = sumo_collisions_s_.find(s.agent_id);
  if (it == sumo_collisions_s_.end()) return false;
  // The window's steps: the history from t - 1 s, the future to t + 8 s.
  const double from_s = s.time_s - static_cast<double>(kHistorySteps - 1) * schedule_.time_s(1) - 1e-6;
  const double to_s = s.time_s + static_cast<double>(kFutureSteps) * schedule_.time_s(1) + 1e-6;
  const auto first = std::lower_bound(it->second.begin(), it->second.end(), from_s);
  return first != it->second.end() && *first <= to_s;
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
