#pragma once
// RAII over Cyclone DDS's C API: a domain with intentloop's configuration, a
// participant (with DDS Security unless told otherwise), and typed writers and
// readers. Loopback only unless the caller passes a configuration file
// (bridge/dds/DDS.md).

#include <dds/dds.h>

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <string>

#include "bridge/dds/security.hpp"

namespace intentloop::dds {

/// A DDS call that failed; the message names the call and Cyclone's reason.
class DdsError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Cyclone's configuration that keeps every packet on `lo`: no multicast, the
/// one peer 127.0.0.1 (without it Cyclone picks the external interface and
/// multicasts discovery). The text is bridge/dds/loopback.xml.
std::string loopback_config();

struct DomainOptions {
  std::uint32_t domain_id = 0;
  /// A Cyclone XML configuration to use instead of the loopback one (to let
  /// DDS reach other hosts); empty for loopback only.
  std::filesystem::path config_file;
  /// DDS Security's files (security.hpp); empty: default_security_dir().
  std::filesystem::path security_dir;
  /// The certificate this process shows.
  Identity identity = Identity::bridge;
  /// No authentication, no access control, no encryption: any participant
  /// that reaches this host can join, read and write. Only behind --dds-insecure.
  bool insecure = false;
};

/// A domain and one participant in it. Every entity made from it dies with it.
class Participant {
 public:
  explicit Participant(const DomainOptions& options = {});
  ~Participant();
  Participant(const Participant&) = delete;
  Participant& operator=(const Participant&) = delete;
  dds_entity_t handle() const { return participant_; }

 private:
  std::shared_ptr<const dds_entity_t> domain_;  // shared by the process's participants of one domain id
  dds_entity_t participant_ = 0;
};

/// Reliable delivery; `transient_local` keeps the last sample for readers that
/// join later (the map), `volatile_` does not (scenes, predictions).
enum class Durability { volatile_, transient_local };

/// An untyped endpoint: the typed ones below add the sample type.
class Endpoint {
 public:
  Endpoint(const Participant& participant, const dds_topic_descriptor_t& type, const std::string& topic, Durability durability,
           bool writer);
  ~Endpoint();
  Endpoint(const Endpoint&) = delete;
  Endpoint& operator=(const Endpoint&) = delete;

  /// Waits until at least one matching reader (for a writer) or writer (for a
  /// reader) is there; false on timeout.
  bool wait_for_match(std::chrono::milliseconds timeout) const;
  dds_entity_t handle() const { return endpoint_; }
  /// Removes a listener (listen_samples), after waiting for a call under way.
  void stop_listening();

 protected:
  void write_sample(const void* sample) const;
  /// Waits for one sample and hands it to `use` (a loan, valid only inside);
  /// false on timeout.
  bool take_sample(std::chrono::milliseconds timeout, const std::function<void(const void*)>& use) const;
  /// From now on hands every arriving sample to `use` on Cyclone's receive
  /// thread (a loan, valid only inside), with no thread to wake in between.
  /// `use` must not throw; it is called until the endpoint is destroyed.
  void listen_samples(std::function<void(const void*)> use);

 private:
  static void on_data_available(dds_entity_t reader, void* self);
  /// Takes what is there; false when nothing was.
  bool take_available(const std::function<void(const void*)>& use) const;

  std::string topic_;
  dds_entity_t topic_entity_ = 0, endpoint_ = 0, waitset_ = 0, condition_ = 0;
  std::function<void(const void*)> listener_use_;
  std::mutex listener_mutex_;  // one call of listener_use_ at a time
};

template <class T>
class Writer : public Endpoint {
 public:
  Writer(const Participant& p, const dds_topic_descriptor_t& type, const std::string& topic, Durability d)
      : Endpoint(p, type, topic, d, true) {}
  void write(const T& sample) const { write_sample(&sample); }
};

template <class T>
class Reader : public Endpoint {
 public:
  Reader(const Participant& p, const dds_topic_descriptor_t& type, const std::string& topic, Durability d)
      : Endpoint(p, type, topic, d, false) {}
  /// One sample, or false on timeout. `use` sees a loaned sample: copy what it needs.
  bool take(std::chrono::milliseconds timeout, const std::function<void(const T&)>& use) const {
    return take_sample(timeout, [&](const void* s) { use(*static_cast<const T*>(s)); });
  }
  /// Every sample from now on, on the receive thread (see listen_samples).
  void listen(std::function<void(const T&)> use) {
    listen_samples([use = std::move(use)](const void* s) { use(*static_cast<const T*>(s)); });
  }
};

}  // namespace intentloop::dds
