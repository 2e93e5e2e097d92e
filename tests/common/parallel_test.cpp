// common/parallel.hpp: slices of independent work, and two threads meeting
// between stages of shared work.

#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <future>
#include <numeric>
#include <stdexcept>
#include <thread>
#include <vector>

#include "common/parallel.hpp"

namespace intentloop {
namespace {

TEST(Parallel, SlicesCoverEveryIndexOnceAndRethrowTheFirstFailure) {
  std::vector<int> hits(101, 0);
  parallel_slices(hits.size(), 3, [&](std::size_t begin, std::size_t end) {
    for (std::size_t i = begin; i < end; ++i) ++hits[i];
  });
  EXPECT_EQ(std::accumulate(hits.begin(), hits.end(), 0), 101);
  EXPECT_EQ(*std::min_element(hits.begin(), hits.end()), 1);
  EXPECT_THROW(parallel_slices(10, 2, [](std::size_t begin, std::size_t) {
                 if (begin > 0) throw std::runtime_error("second slice");
               }),
               std::runtime_error);
}

// Each stage's writes are seen by the other thread after the meeting.
TEST(Parallel, RendezvousOrdersTheStagesOfTwoThreads) {
  Rendezvous meeting;
  std::vector<int> mine(50), theirs(50);
  std::atomic<int> mismatches = 0;
  std::thread other([&] {
    for (int s = 0; s < 50; ++s) {
      theirs[static_cast<std::size_t>(s)] = s;
      meeting.meet();
      if (mine[static_cast<std::size_t>(s)] != -s) ++mismatches;
    }
  });
  for (int s = 0; s < 50; ++s) {
    mine[static_cast<std::size_t>(s)] = -s;
    meeting.meet();
    if (theirs[static_cast<std::size_t>(s)] != s) ++mismatches;
  }
  other.join();
  EXPECT_EQ(mismatches.load(), 0);
}

// A thread that fails breaks the meeting off: the other stops at its next
// meeting instead of hanging, and after reset the two meet again.
TEST(Parallel, RendezvousBrokenOffStopsTheOtherThread) {
  Rendezvous meeting;
  auto waiting = std::async(std::launch::async, [&] {
    meeting.meet();
    meeting.meet();  // the other never comes to this one
  });
  meeting.meet();
  meeting.break_off();
  ASSERT_EQ(waiting.wait_for(std::chrono::seconds(10)), std::future_status::ready);
  EXPECT_THROW(waiting.get(), Rendezvous::Broken);
  EXPECT_THROW(meeting.meet(), Rendezvous::Broken);
  meeting.reset();
  auto again = std::async(std::launch::async, [&] { meeting.meet(); });
  meeting.meet();
  EXPECT_NO_THROW(again.get());
}

}  // namespace
}  // namespace intentloop
