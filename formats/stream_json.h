// The time stamps of the daemon's stream (SPEC §9.3); the lines themselves are
// built by rig/lines.h.
#pragma once

#include <cstdint>
#include <string>

namespace tensorcal::formats {

// ISO 8601 UTC with milliseconds, from nanoseconds since the epoch.
std::string IsoTime(int64_t utc_ns);

}  // namespace tensorcal::formats
