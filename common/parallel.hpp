#pragma once
// Threads working together: slices of independent work, and two threads
// meeting between the stages of shared work.

#include <algorithm>
#include <condition_variable>
#include <cstddef>
#include <cstdint>
#include <exception>
#include <mutex>
#include <thread>
#include <vector>

namespace intentloop {

/// Splits [0, n) into contiguous slices, one per worker thread; the first
/// exception a slice throws is rethrown once all have finished. Slices are
/// independent, so the result is the same as one thread's.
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

/// Where two threads meet between the stages of shared work (the two training
/// replicas). When one fails it breaks the meeting off, and the other stops at
/// its next meeting instead of waiting for ever.
class Rendezvous {
 public:
  struct Broken {};
  /// Returns once both threads have arrived; throws Broken once broken off.
  void meet() {
    std::unique_lock lock(mutex_);
    if (broken_) throw Broken{};
    const std::uint64_t round = round_;
    if (++arrived_ == 2) {
      arrived_ = 0;
      ++round_;
      met_.notify_all();
      return;
    }
    met_.wait(lock, [&] { return round_ != round || broken_; });
    if (round_ == round) throw Broken{};
  }
  void break_off() {
    std::lock_guard lock(mutex_);
    broken_ = true;
    met_.notify_all();
  }
  /// For the next piece of work, once both threads have left the last.
  void reset() {
    std::lock_guard lock(mutex_);
    broken_ = false;
    arrived_ = 0;
  }

 private:
  std::mutex mutex_;
  std::condition_variable met_;
  std::uint64_t round_ = 0;
  int arrived_ = 0;
  bool broken_ = false;
};

}  // namespace intentloop
