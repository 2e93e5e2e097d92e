#include "bridge/dds/endpoint.hpp"

#include "loopback_config.hpp"  // generated from bridge/dds/loopback.xml
#include "common/read_file.hpp"

#include <fstream>
#include <map>
#include <mutex>
#include <sstream>

namespace intentloop::dds {
namespace {

dds_entity_t check(dds_entity_t result, const std::string& what) {
  if (result < 0) throw DdsError("DDS: cannot " + what + ": " + dds_strretcode(result));
  return result;
}

std::string read_config(const std::filesystem::path& file) {
  try {
    return read_file_bytes(file);
  } catch (const std::runtime_error& e) {
    throw DdsError(std::string(e.what()) + " (the DDS configuration)");
  }
}

}  // namespace

std::string loopback_config() { return kLoopbackXml; }

// The domain is created with our configuration before any participant, so
// CYCLONEDDS_URI and Cyclone's defaults (the external interface) never apply.
// It lives while a participant of this process uses it: deleting a domain
// deletes everything in it.
std::shared_ptr<const dds_entity_t> shared_domain(const DomainOptions& options) {
  static std::mutex mutex;
  static std::map<std::uint32_t, std::weak_ptr<const dds_entity_t>> domains;
  std::lock_guard lock(mutex);
  if (auto live = domains[options.domain_id].lock()) return live;
  const std::string config = options.config_file.empty() ? loopback_config() : read_config(options.config_file);
  const dds_entity_t domain = check(dds_create_domain(options.domain_id, config.c_str()),
                                    "create DDS domain " + std::to_string(options.domain_id));
  std::shared_ptr<const dds_entity_t> made(new dds_entity_t(domain), [](const dds_entity_t* d) {
    dds_delete(*d);
    delete d;
  });
  domains[options.domain_id] = made;
  return made;
}

Participant::Participant(const DomainOptions& options) : domain_(shared_domain(options)) {
  dds_qos_t* qos = dds_create_qos();
  try {
    if (!options.insecure) {
      const SecurityFiles files = ensure_security_files(options.security_dir.empty() ? default_security_dir() : options.security_dir);
      set_security_properties(qos, files, options.identity);
    }
    participant_ = check(dds_create_participant(options.domain_id, qos, nullptr),
                         std::string("create a participant") + (options.insecure ? "" : " with DDS Security"));
  } catch (...) {
    dds_delete_qos(qos);
    throw;
  }
  dds_delete_qos(qos);
}

Participant::~Participant() { dds_delete(participant_); }

Endpoint::Endpoint(const Participant& participant, const dds_topic_descriptor_t& type, const std::string& topic,
                   Durability durability, bool writer)
    : topic_(topic) {
  dds_qos_t* qos = dds_create_qos();
  dds_qset_reliability(qos, DDS_RELIABILITY_RELIABLE, DDS_SECS(1));
  dds_qset_history(qos, DDS_HISTORY_KEEP_LAST, 1);
  dds_qset_durability(qos, durability == Durability::transient_local ? DDS_DURABILITY_TRANSIENT_LOCAL : DDS_DURABILITY_VOLATILE);
  try {
    topic_entity_ = check(dds_create_topic(participant.handle(), &type, topic.c_str(), qos, nullptr), "create topic " + topic);
    endpoint_ = writer ? dds_create_writer(participant.handle(), topic_entity_, qos, nullptr)
                       : dds_create_reader(participant.handle(), topic_entity_, qos, nullptr);
    check(endpoint_, std::string("create a ") + (writer ? "writer" : "reader") + " of " + topic);
    check(dds_set_status_mask(endpoint_, writer ? DDS_PUBLICATION_MATCHED_STATUS : DDS_SUBSCRIPTION_MATCHED_STATUS),
          "watch the matches of " + topic);
    waitset_ = check(dds_create_waitset(participant.handle()), "create a waitset");
    if (!writer) {
      condition_ = check(dds_create_readcondition(endpoint_, DDS_ANY_STATE), "create a read condition on " + topic);
      check(dds_waitset_attach(waitset_, condition_, condition_), "wait on " + topic);
    }
  } catch (...) {
    dds_delete_qos(qos);
    throw;
  }
  dds_delete_qos(qos);
}

Endpoint::~Endpoint() {
  // Deleting the reader waits for a listener call under way; none starts after.
  if (waitset_ > 0) dds_delete(waitset_);
  if (endpoint_ > 0) dds_delete(endpoint_);
  if (topic_entity_ > 0) dds_delete(topic_entity_);
}

bool Endpoint::wait_for_match(std::chrono::milliseconds timeout) const {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  for (;;) {
    dds_publication_matched_status_t pub{};
    dds_subscription_matched_status_t sub{};
    std::uint32_t count = 0;
    if (dds_get_publication_matched_status(endpoint_, &pub) == DDS_RETCODE_OK) count = pub.current_count;
    else if (dds_get_subscription_matched_status(endpoint_, &sub) == DDS_RETCODE_OK) count = sub.current_count;
    if (count > 0) return true;
    if (std::chrono::steady_clock::now() >= deadline) return false;
    dds_sleepfor(DDS_MSECS(2));
  }
}

void Endpoint::write_sample(const void* sample) const {
  check(dds_write(endpoint_, sample), "write to " + topic_);
}

bool Endpoint::take_available(const std::function<void(const void*)>& use) const {
  for (;;) {
    void* samples[1] = {nullptr};
    dds_sample_info_t info{};
    const dds_return_t n = dds_take(endpoint_, samples, &info, 1, 1);
    check(n, "take from " + topic_);
    if (n == 0) return false;
    struct ReturnLoan {
      dds_entity_t reader;
      void** samples;
      ~ReturnLoan() { dds_return_loan(reader, samples, 1); }
    } loan{endpoint_, samples};
    if (info.valid_data) {
      use(samples[0]);
      return true;
    }
    // a disposal or unregistration: nothing to hand on
  }
}

bool Endpoint::take_sample(std::chrono::milliseconds timeout, const std::function<void(const void*)>& use) const {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  for (;;) {
    if (take_available(use)) return true;
    const auto left = deadline - std::chrono::steady_clock::now();
    if (left <= std::chrono::steady_clock::duration::zero()) return false;
    const auto left_ns = std::chrono::duration_cast<std::chrono::nanoseconds>(left).count();
    check(dds_waitset_wait(waitset_, nullptr, 0, static_cast<dds_duration_t>(left_ns)), "wait on " + topic_);
  }
}

void Endpoint::on_data_available(dds_entity_t, void* self) {
  auto* endpoint = static_cast<Endpoint*>(self);
  std::lock_guard lock(endpoint->listener_mutex_);
  try {
    while (endpoint->take_available(endpoint->listener_use_)) {
    }
  } catch (const DdsError&) {
    // A take that fails here fails again on the owner's next call, which reports it.
  }
}

void Endpoint::stop_listening() {
  // Cyclone waits here for a listener call in progress.
  dds_set_listener(endpoint_, nullptr);
}

void Endpoint::listen_samples(std::function<void(const void*)> use) {
  listener_use_ = std::move(use);
  dds_listener_t* listener = dds_create_listener(this);
  dds_lset_data_available(listener, &Endpoint::on_data_available);
  const dds_return_t rc = dds_set_listener(endpoint_, listener);
  dds_delete_listener(listener);
  check(rc, "listen on " + topic_);
  check(dds_set_status_mask(endpoint_, DDS_SUBSCRIPTION_MATCHED_STATUS | DDS_DATA_AVAILABLE_STATUS), "watch " + topic_);
  // Samples that came before the listener: a data-available edge may never follow.
  on_data_available(endpoint_, this);
}

}  // namespace intentloop::dds
