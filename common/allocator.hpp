#pragma once
// glibc malloc, told to keep what is freed: on this VM page faults are dear,
// and by default malloc maps large blocks afresh and returns freed memory to
// the kernel, to fault it back in on the next step (torch's tensors, record's
// sample batches). See shared/reference/libtorch-cpu-costs.md.

#include <malloc.h>
#include <sys/mman.h>
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdlib>

#include <mutex>

namespace intentloop {

/// Idempotent; call before the first large allocation.
inline void keep_freed_memory() {
  static std::once_flag once;
  std::call_once(once, [] {
    // glibc caps the mmap threshold at 32 MiB on 64-bit; below that, blocks come
    // from the heap, and a trim threshold this high keeps them there.
    mallopt(M_MMAP_THRESHOLD, 32 * 1024 * 1024);
    mallopt(M_TRIM_THRESHOLD, 1 << 30);
  });
}

/// For two threads that both allocate much and free it all every step (the
/// two training replicas): one malloc arena, shared. glibc gives a new thread
/// an arena of its own, and unmaps any of that arena's 64 MiB heaps as soon as
/// it is wholly free, whatever M_TRIM_THRESHOLD says, so the second replica
/// faulted its working set in afresh every step (predictor/model/MODEL.md has the
/// measurements). Not for record: there SUMO and the writer thread would
/// contend for the one arena's lock. glibc reads the limit when the process's
/// second thread first allocates, so this must come before any thread starts.
/// Idempotent.
inline void share_one_malloc_arena() {
  static std::once_flag once;
  std::call_once(once, [] { mallopt(M_ARENA_MAX, 1); });
}

/// Linux 6.1's MADV_COLLAPSE, which glibc 2.36's headers do not name yet; an
/// older kernel refuses it, and nothing changes but the speed.
constexpr int kMadvCollapse = 25;

namespace detail {

// Grows the heap by a block of bytes / 4 (and the pad M_TOP_PAD asks for),
// advises huge pages on it, and frees the block into the heap's top.
inline void grow_heap_in_huge_pages(std::size_t bytes) {
  // From the heap (below the mmap threshold): it grows by the block and the pad.
  void* block = std::malloc(bytes / 4);
  if (block == nullptr) return;
  constexpr std::uintptr_t kHuge = 2u << 20;
  const auto begin = reinterpret_cast<std::uintptr_t>(block);
  const auto from = (begin + kHuge - 1) & ~(kHuge - 1);
  const auto to = reinterpret_cast<std::uintptr_t>(sbrk(0)) & ~(kHuge - 1);
  if (to <= from) {  // not a whole huge page: nothing to advise
    std::free(block);
    return;
  }
  madvise(reinterpret_cast<void*>(from), to - from, MADV_HUGEPAGE);
  // malloc wrote its next header just past `block`, before the advice, in a
  // 4 KiB page: the 2 MiB around it would come in 511 more small faults.
  const auto header = (begin + bytes / 4) & ~(kHuge - 1);
  if (header >= from && header + kHuge <= to) madvise(reinterpret_cast<void*>(header), kHuge, kMadvCollapse);
  std::free(block);  // stays in the heap: the trim threshold keeps it
  // The next blocks would start where `block` did, below the first huge page:
  // up to 2 MiB of small faults (~4 ms, most of what is left). A block over
  // that gap, never touched nor freed, makes them start at the huge pages.
  constexpr std::uintptr_t kChunkHeader = 16;  // glibc's, before each block
  if (from - begin > 4 * kChunkHeader) {
    [[maybe_unused]] static void* const gap = std::malloc(from - begin - kChunkHeader);
  }
}

}  // namespace detail

/// For a command that builds one large structure and exits (`map info`): on
/// this VM its time goes to first touches of fresh 4 KiB pages (Berlin: 9,300
/// faults for 39 MB, ~8 us each). Grows the heap by `bytes` at once and asks
/// for transparent huge pages on it (THP is "madvise" on Debian), so the same
/// memory comes in a few 2 MiB faults. A hint: if the kernel says no (or a
/// sanitizer's malloc does not use the heap), nothing changes but the speed.
inline void prefer_huge_pages(std::size_t bytes) {
  keep_freed_memory();
  mallopt(M_TOP_PAD, static_cast<int>(bytes));
  detail::grow_heap_in_huge_pages(bytes);
  mallopt(M_TOP_PAD, 128 * 1024);  // glibc's default again
}

}  // namespace intentloop
