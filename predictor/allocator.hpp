#pragma once
// glibc malloc, told to keep what is freed: on this VM page faults are dear,
// and by default malloc maps large blocks afresh and returns freed memory to
// the kernel, to fault it back in on the next step (torch's tensors, record's
// sample batches). See shared/reference/libtorch-cpu-costs.md.

#include <malloc.h>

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

}  // namespace intentloop
