#include "predictor/plugin_library.hpp"

#include <dlfcn.h>

#include <filesystem>
#include <stdexcept>

namespace intentloop {
namespace {

/// The folder of the library this function is in (libintentloop_predictor.so).
std::filesystem::path own_library_dir() {
  Dl_info info{};
  if (dladdr(reinterpret_cast<void*>(&own_library_dir), &info) == 0 || info.dli_fname == nullptr) {
    throw std::runtime_error("cannot tell where libintentloop_predictor.so was loaded from (dladdr failed)");
  }
  return std::filesystem::path(info.dli_fname).parent_path();
}

}  // namespace

void* open_plugin_library(const std::string& file_name, const std::string& entry, const std::string& what, bool global) {
  const std::filesystem::path file = own_library_dir() / file_name;
  // RTLD_NODELETE: objects the library made (weights, Python objects) have their deleters in it; it must outlive them.
  void* handle = dlopen(file.c_str(), RTLD_NOW | (global ? RTLD_GLOBAL : RTLD_LOCAL) | RTLD_NODELETE);
  if (handle == nullptr) throw std::runtime_error("cannot load the " + what + " " + file.string() + ": " + dlerror());
  void* function = dlsym(handle, entry.c_str());
  if (function == nullptr) throw std::runtime_error(file.string() + ": no " + entry + " in it (not intentloop's " + what + ")");
  return function;
}

void check_plugin_abi(const std::string& file_name, const std::string& what, int found, int expected) {
  if (found == expected) return;
  throw std::runtime_error(file_name + ": built for another version of intentloop (" + what + " ABI " + std::to_string(found) +
                           ", this build expects " + std::to_string(expected) + ")");
}

}  // namespace intentloop
