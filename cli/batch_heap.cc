// malloc tuned for a batch command's large arrays: kept in the heap, on huge pages.
#include "cli/batch_heap.h"

#include <malloc.h>
#include <sys/mman.h>

#include <cstdint>
#include <cstdlib>

namespace tensorcal::cli {

void PrepareHeapForBatch(size_t bytes) {
  constexpr size_t kHuge = size_t{2} << 20;
  constexpr int kMmapAbove = 64 << 20;
  mallopt(M_MMAP_THRESHOLD, kMmapAbove);  // below it: from the heap, reusable
  mallopt(M_TRIM_THRESHOLD, -1);          // never hand freed pages back mid-run
  mallopt(M_TOP_PAD, 16 << 20);           // grow in big steps, not page by page
  if (bytes < kHuge || bytes >= static_cast<size_t>(kMmapAbove)) return;
  void* p = std::malloc(bytes);  // grows the heap by `bytes`...
  if (p == nullptr) return;
  const auto a = (reinterpret_cast<uintptr_t>(p) + kHuge - 1) & ~(kHuge - 1);
  const auto e = (reinterpret_cast<uintptr_t>(p) + bytes) & ~(kHuge - 1);
  if (e > a) madvise(reinterpret_cast<void*>(a), e - a, MADV_HUGEPAGE);
  std::free(p);  // ...which stays there, untrimmed, for the arrays to come
}

}  // namespace tensorcal::cli
