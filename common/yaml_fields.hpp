#pragma once
// Reading YAML mappings whose keys must all be known, with errors that name
// the file, the line and the dotted key (scenario, sweep and model config
// files). `Error` is the exception type thrown, constructed from the message.

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <set>
#include <string>


namespace intentloop {

// A YAML mapping whose keys must all be known: every read marks a key as used,
// and finish() reports the first key nobody read.
template <class Error>
class YamlFields {
 public:
  YamlFields(const YAML::Node& node, std::string file, std::string path) : node_(node), file_(std::move(file)), path_(std::move(path)) {
    if (!node_.IsMap()) fail(node_, "'" + path_ + "' must be a mapping");
  }

  [[noreturn]] void fail(const YAML::Node& at, const std::string& message) const {
    const int line = at.Mark().line >= 0 ? at.Mark().line + 1 : 0;
    throw Error(file_ + (line > 0 ? ":" + std::to_string(line) : "") + ": " + message);
  }

  bool has(const std::string& key) const { return static_cast<bool>(node_[key]); }

  YAML::Node take(const std::string& key) {
    known_.insert(key);
    return node_[key];
  }

  template <class T>
  T get(const std::string& key, T fallback) {
    const YAML::Node v = take(key);
    if (!v) return fallback;
    try {
      return v.as<T>();
    } catch (const YAML::Exception&) {
      fail(v, "'" + name(key) + "' has a bad value '" + (v.IsScalar() ? v.Scalar() : std::string("<not a scalar>")) + "'");
    }
  }

  double positive(const std::string& key, double fallback, bool allow_zero = false) {
    const double v = get<double>(key, fallback);
    if (!std::isfinite(v) || v < 0.0 || (!allow_zero && v == 0.0)) {
      fail(node_[key], "'" + name(key) + "' must be " + (allow_zero ? "non-negative" : "positive") + ", got " + std::to_string(v));
    }
    return v;
  }

  int count(const std::string& key, int fallback, int min) {
    const int v = get<int>(key, fallback);
    if (v < min) fail(node_[key], "'" + name(key) + "' must be at least " + std::to_string(min) + ", got " + std::to_string(v));
    return v;
  }

  YamlFields child(const std::string& key) { return YamlFields(take(key), file_, name(key)); }

  void finish() const {
    for (const auto& kv : node_) {
      const std::string key = kv.first.as<std::string>();
      if (!known_.contains(key)) {
        std::string allowed;
        for (const auto& k : known_) allowed += (allowed.empty() ? "" : ", ") + k;
        fail(kv.first, "unknown key '" + name(key) + "' (known here: " + allowed + ")");
      }
    }
  }

  std::string name(const std::string& key) const { return path_.empty() ? key : path_ + "." + key; }
  const std::string& file() const { return file_; }

 private:
  YAML::Node node_;
  std::string file_;
  std::string path_;
  std::set<std::string> known_;
};

}  // namespace intentloop
