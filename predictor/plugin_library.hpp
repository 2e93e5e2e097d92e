#pragma once
// Libraries loaded on first use beside libintentloop_predictor.so (the
// model's torch half, the Python interpreter): found, opened and checked in
// one place.

#include <mutex>
#include <string>

namespace intentloop {

/// Opens `file_name` from the folder libintentloop_predictor.so was loaded
/// from and returns the address of its function `entry`. `what` names the library in
/// errors ("model library"). With `global`, its symbols serve later libraries
/// (Python's extension modules need libpython's). Throws std::runtime_error
/// naming the path and the reason.
void* open_plugin_library(const std::string& file_name, const std::string& entry, const std::string& what, bool global);

/// The ABI check of a plugin's table: throws naming the file and both numbers.
void check_plugin_abi(const std::string& file_name, const std::string& what, int found, int expected);

/// A plugin's table of functions (`Api`, whose default `abi` is the one this
/// build expects), loaded the first time it is asked for; a failure throws
/// and the next call tries again.
template <class Api>
const Api& plugin_table(const char* file_name, const char* entry, const char* what, bool global) {
  static std::mutex mutex;
  static const Api* api = nullptr;
  const std::lock_guard<std::mutex> lock(mutex);
  if (api == nullptr) {
    using Entry = const Api* (*)();
    const Api* loaded = reinterpret_cast<Entry>(open_plugin_library(file_name, entry, what, global))();
    check_plugin_abi(file_name, what, loaded ? loaded->abi : -1, Api{}.abi);
    api = loaded;
  }
  return *api;
}

}  // namespace intentloop
