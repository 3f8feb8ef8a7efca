// Timestamps every driver puts on what it receives: monotonic and UTC, on arrival.
#pragma once

#include <time.h>

#include <cstdint>

namespace tensorcal::drivers {

struct Timestamp {
  int64_t mono_ns = 0;  // CLOCK_MONOTONIC: for intervals, never jumps
  int64_t utc_ns = 0;   // CLOCK_REALTIME: for the record, may jump

  static Timestamp Now() {
    timespec m{}, u{};
    clock_gettime(CLOCK_MONOTONIC, &m);
    clock_gettime(CLOCK_REALTIME, &u);
    return {m.tv_sec * 1'000'000'000LL + m.tv_nsec,
            u.tv_sec * 1'000'000'000LL + u.tv_nsec};
  }
};

}  // namespace tensorcal::drivers
