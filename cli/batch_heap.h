// Sets malloc up for a batch command that builds large arrays once (calibrate on
// a big posture set), so that their pages are faulted in 2 MB at a time and kept.
#pragma once

#include <cstddef>

namespace tensorcal::cli {

// Keeps freed memory in the heap (no trimming, no per-allocation mmap below
// 64 MB) and grows the heap once by `bytes`, asking the kernel for transparent
// huge pages over it (THP "madvise" mode, Debian's default). The calibration's
// arrays are then allocated, freed and reallocated inside that region instead of
// being mapped, first-touched 4 kB at a time and unmapped again. Without THP it
// still saves the re-faulting; it never fails, and costs only address space
// beyond what the command touches. Call once, before the big allocations.
void PrepareHeapForBatch(size_t bytes);

}  // namespace tensorcal::cli
