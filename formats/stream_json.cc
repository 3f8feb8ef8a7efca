// The time stamps of the daemon's stream lines.
#include "formats/stream_json.h"

#include <cctype>
#include <cstdio>
#include <ctime>

namespace tensorcal::formats {
std::string IsoTime(int64_t utc_ns) {
  const std::time_t secs = static_cast<std::time_t>(utc_ns / 1'000'000'000);
  const int ms = static_cast<int>((utc_ns % 1'000'000'000) / 1'000'000);
  std::tm tm{};
  gmtime_r(&secs, &tm);
  const int year = tm.tm_year + 1900;
  if (year < 0 || year > 9999 || ms < 0) {  // outside what the stream can carry
    char b[96];
    std::snprintf(b, sizeof b, "%04d-%02d-%02dT%02d:%02d:%02d.%03dZ", year, tm.tm_mon + 1,
                  tm.tm_mday, tm.tm_hour, tm.tm_min, tm.tm_sec, ms);
    return b;
  }
  // Digits written directly: every stream line has one, and snprintf's format
  // parsing was a fifth of a TENSOR line's cost. Same bytes as the branch above.
  std::string s = "0000-00-00T00:00:00.000Z";
  auto put = [&s](size_t at, int v, int width) {
    for (int k = width - 1; k >= 0; --k, v /= 10)
      s[at + k] = static_cast<char>('0' + v % 10);
  };
  put(0, year, 4);
  put(5, tm.tm_mon + 1, 2);
  put(8, tm.tm_mday, 2);
  put(11, tm.tm_hour, 2);
  put(14, tm.tm_min, 2);
  put(17, tm.tm_sec, 2);
  put(20, ms, 3);
  return s;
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
