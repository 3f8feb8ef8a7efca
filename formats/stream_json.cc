// The time stamps of the daemon's stream lines.
#include "formats/stream_json.h"

#include <algorithm>
#include <cctype>
#include <cstdio>
#include <cstring>
#include <ctime>

namespace tensorcal::formats {
namespace {

// Year, month and day of a day count since 1970-01-01 (H. Hinnant's
// civil_from_days): gmtime_r's date without its lock and time zone checks.
void CivilFromDays(int64_t z, int* year, int* month, int* day) {
  z += 719468;
  const int64_t era = (z >= 0 ? z : z - 146096) / 146097;
  const int64_t doe = z - era * 146097;
  const int64_t yoe = (doe - doe / 1460 + doe / 36524 - doe / 146096) / 365;
  const int64_t doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
  const int64_t mp = (5 * doy + 2) / 153;
  *day = static_cast<int>(doy - (153 * mp + 2) / 5 + 1);
  *month = static_cast<int>(mp < 10 ? mp + 3 : mp - 9);
  *year = static_cast<int>(yoe + era * 400 + (*month <= 2 ? 1 : 0));
}

}  // namespace

std::string_view IsoTime(int64_t utc_ns, char (&buf)[kIsoTimeMax]) {
  // Before 1970 (a negative remainder, maybe a negative year): gmtime_r and
  // snprintf. From 1970 on, int64 nanoseconds end in 2262: four digits.
  if (utc_ns < 0) {
    const std::time_t secs = static_cast<std::time_t>(utc_ns / 1'000'000'000);
    const int ms = static_cast<int>((utc_ns % 1'000'000'000) / 1'000'000);
    std::tm tm{};
    gmtime_r(&secs, &tm);
    const int n = std::snprintf(buf, sizeof buf, "%04d-%02d-%02dT%02d:%02d:%02d.%03dZ",
                                tm.tm_year + 1900, tm.tm_mon + 1, tm.tm_mday, tm.tm_hour,
                                tm.tm_min, tm.tm_sec, ms);
    return {buf, static_cast<size_t>(std::clamp(n, 0, int{sizeof buf} - 1))};
  }
  // Digits written directly: every stream line has one, and snprintf's format
  // parsing was a fifth of a TENSOR line's cost. Same bytes as the branch above.
  const int64_t secs = utc_ns / 1'000'000'000, sod = secs % 86400;
  int year = 0, month = 0, day = 0;
  CivilFromDays(secs / 86400, &year, &month, &day);
  std::memcpy(buf, "0000-00-00T00:00:00.000Z", 25);
  auto put = [&buf](size_t at, int64_t v, int width) {
    for (int k = width - 1; k >= 0; --k, v /= 10)
      buf[at + k] = static_cast<char>('0' + v % 10);
  };
  put(0, year, 4);
  put(5, month, 2);
  put(8, day, 2);
  put(11, sod / 3600, 2);
  put(14, sod / 60 % 60, 2);
  put(17, sod % 60, 2);
  put(20, utc_ns % 1'000'000'000 / 1'000'000, 3);
  return {buf, 24};
}

std::string IsoTime(int64_t utc_ns) {
  char b[kIsoTimeMax];
  return std::string(IsoTime(utc_ns, b));
}

std::optional<int64_t> ParseIsoTime(std::string_view text) {
  std::tm tm{};
  int ms = 0, used = 0;
  const std::string t(text);
  if (std::sscanf(t.c_str(), "%4d-%2d-%2dT%2d:%2d:%2d%n", &tm.tm_year, &tm.tm_mon,
                  &tm.tm_mday, &tm.tm_hour, &tm.tm_min, &tm.tm_sec, &used) != 6)
    return std::nullopt;
  size_t at = static_cast<size_t>(used);
  if (at < t.size() && t[at] == '.') {
    int digits = 0;
    for (++at; at < t.size() && std::isdigit(static_cast<unsigned char>(t[at])); ++at)
      if (digits++ < 3) ms = ms * 10 + (t[at] - '0');
    for (; digits < 3; ++digits) ms *= 10;
  }
  if (at + 1 != t.size() || t[at] != 'Z') return std::nullopt;
  tm.tm_year -= 1900;
  tm.tm_mon -= 1;
  const std::time_t secs = timegm(&tm);
  return int64_t{secs} * 1'000'000'000 + int64_t{ms} * 1'000'000;
}

}  // namespace tensorcal::formats
