#pragma once
// Libraries loaded on first use beside libintentloop_predictor.so (the
// model's torch half, the Python interpreter): found, opened and checked in
// one place.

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

}  // namespace intentloop
