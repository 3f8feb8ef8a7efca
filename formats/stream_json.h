// The time stamps of the daemon's stream (docs/stream.md#conventions); the lines
// themselves are built by rig/lines.h.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

namespace tensorcal::formats {

// ISO 8601 UTC with milliseconds, from nanoseconds since the epoch.
std::string IsoTime(int64_t utc_ns);
// The same bytes written into buf, for the per-frame path (no allocation).
inline constexpr size_t kIsoTimeMax = 96;
std::string_view IsoTime(int64_t utc_ns, char (&buf)[kIsoTimeMax]);
// Back: "YYYY-MM-DDTHH:MM:SS[.fff]Z" to nanoseconds; nullopt when it is not that.
std::optional<int64_t> ParseIsoTime(std::string_view text);

}  // namespace tensorcal::formats
