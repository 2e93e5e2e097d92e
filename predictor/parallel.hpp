#pragma once
// Splits [0, n) into contiguous slices, one per worker thread; the first
// exception a slice throws is rethrown once all have finished. Slices are
// independent, so the result is the same as one thread's.

#include <algorithm>
#include <cstddef>
#include <exception>
#include <thread>
#include <vector>

namespace intentloop {

template <class Fn>
void parallel_slices(std::size_t n, int threads, Fn&& slice) {
  const std::size_t workers = std::min<std::size_t>(static_cast<std::size_t>(std::max(1, threads)), n);
  if (workers <= 1) {
    slice(std::size_t{0}, n);
    return;
  }
  std::vector<std::exception_ptr> failures(workers);
  auto run = [&](std::size_t w) {
    try {
      slice(w * n / workers, (w + 1) * n / workers);
    } catch (...) {
      failures[w] = std::current_exception();
    }
  };
  {
    std::vector<std::jthread> pool;
    for (std::size_t w = 1; w < workers; ++w) pool.emplace_back(run, w);
    run(0);  // on the calling thread, whose thread-local state (allocator arena, torch settings) is warm
  }
  for (const std::exception_ptr& f : failures) {
    if (f) std::rethrow_exception(f);
  }
}

}  // namespace intentloop
