// The daemon's stream lines.
#include "formats/stream_json.h"

#include <cstdio>
#include <ctime>

namespace tensorcal::formats {
namespace {

void Num(std::string* s, double v, const char* fmt = "%.4f") {
  char b[48];
  std::snprintf(b, sizeof b, fmt, v);
  *s += b;
}

void Str(std::string* s, const std::string& v) {
  *s += '"';
  for (char c : v) {
    if (c == '"' || c == '\\') {
      *s += '\\';
      *s += c;
    } else if (static_cast<unsigned char>(c) < 0x20) {
      char b[8];
      std::snprintf(b, sizeof b, "\\u%04x", c);
      *s += b;
    } else {
      *s += c;
    }
  }
  *s += '"';
}

}  // namespace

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

std::string FormatTensorLine(const TensorLine& l) {
  std::string s = "{\"class\":\"TENSOR\",\"time\":\"" + IsoTime(l.utc_ns) + "\",\"t\":";
  Num(&s, l.t, "%.6f");
  s += ",\"seq\":" + std::to_string(l.seq) + ",\"b\":[";
  for (int a = 0; a < 3; ++a) {
    if (a) s += ',';
    Num(&s, l.tensor.centre[a]);
  }
  s += "],\"tmi\":";
  Num(&s, l.tensor.tmi);
  s += ",\"G\":[";
  for (int i = 0; i < 3; ++i) {
    s += i ? ",[" : "[";
    for (int j = 0; j < 3; ++j) {
      if (j) s += ',';
      Num(&s, l.tensor.g(i, j));
    }
    s += ']';
  }
  s += ']';
  const auto m = l.tensor.measured.ToArray();
  for (int j = 0; j < 6; ++j) {
    s += ",\"";
    s += calib::kTensorNames[j];
    s += "\":";
    Num(&s, m[j]);
  }
  s += ",\"calibration\":";
  Str(&s, l.calibration);
  if (l.gap) {
    s += ",\"gap\":true,\"gap_reason\":";
    Str(&s, l.gap_reason);
  }
  s += "}";
  return s;
}

}  // namespace tensorcal::formats
