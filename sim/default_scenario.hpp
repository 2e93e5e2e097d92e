#pragma once
// The built-in default scenario the quick start runs until scenario files exist.

#include <filesystem>

namespace intentloop {

/// A 4x4 grid with 2-lane roads, traffic lights, sidewalks, bike lanes and
/// crossings, generated once with netgenerate into `cache_dir` and reused.
std::filesystem::path default_scenario_net(const std::filesystem::path& cache_dir);

}  // namespace intentloop
