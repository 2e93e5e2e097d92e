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

/// For a command that builds one large structure and exits (`map info`): on
/// this VM its time goes to first touches of fresh 4 KiB pages (Berlin: 9,300
/// faults for 39 MB). Grows the heap by `bytes` at once and asks for
/// transparent huge pages on it (THP is "madvise" on Debian), so the same
/// memory comes in a few 2 MiB faults. A hint: if the kernel says no, nothing
/// changes but the speed.
inline void prefer_huge_pages(std::size_t bytes) {
  keep_freed_memory();
  mallopt(M_TOP_PAD, static_cast<int>(bytes));
  // From the heap (below the mmap threshold): it grows by the block and the pad.
  void* block = std::malloc(bytes / 4);
  if (block == nullptr) return;
  constexpr std::uintptr_t kHuge = 2u << 20;
  const auto from = (reinterpret_cast<std::uintptr_t>(block) + kHuge - 1) & ~(kHuge - 1);
  const auto to = reinterpret_cast<std::uintptr_t>(sbrk(0)) & ~(kHuge - 1);
  if (to > from) madvise(reinterpret_cast<void*>(from), to - from, MADV_HUGEPAGE);
  std::free(block);  // stays in the heap: the trim threshold keeps it
  mallopt(M_TOP_PAD, 128 * 1024);  // glibc's default again
}

}  // namespace intentloop
