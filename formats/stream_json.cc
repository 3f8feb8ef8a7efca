// The time stamps of the daemon's stream lines.
#include "formats/stream_json.h"

#include <cstdio>
#include <ctime>

namespace tensorcal::formats {
std::string IsoTime(int64_t utc_ns) {
  const std::time_t secs = static_cast<std::time_t>(utc_ns / 1'000'000'000);
  const int ms = static_cast<int>((utc_ns % 1'000'000'000) / 1'000'000);
  std::tm tm{};
  gmtime_r(&secs, &tm);
  char b[96];
  std::snprintf(b, sizeof b, "%04d-%02d-%02dT%02d:%02d:%02d.%03dZ", tm.tm_year + 1900,
                tm.tm_mon + 1, tm.tm_mday, tm.tm_hour, tm.tm_min, tm.tm_sec, ms);
  return b;
}

}  // namespace tensorcal::formats
