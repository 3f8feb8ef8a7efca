// JsonWriter: the one way stream lines are built.
#include "rig/json_writer.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>

namespace tensorcal::rig {

void AppendJsonNumber(std::string* s, double v) {
  // nlohmann's Grisu2 is not always the shortest round trip (3.1938506563432883e+17
  // where std::to_chars gives 16 digits), so its bytes come from nlohmann itself;
  // only the CALIBRATION line uses it, never the per-frame path.
  *s += nlohmann::json(v).dump();
}

namespace {

// True for the bytes a JSON string cannot hold as they are.
bool NeedsEscape(char c) {
  return c == '"' || c == '\\' || static_cast<unsigned char>(c) < 0x20;
}

}  // namespace

void AppendJsonString(std::string* s, std::string_view v) {
  *s += '"';
  // Keys, ids, times: one append (a lambda, so that the test is inlined).
  if (std::none_of(v.begin(), v.end(), [](char c) { return NeedsEscape(c); })) {
    s->append(v);
    *s += '"';
    return;
  }
  for (char c : v) {
    switch (c) {
      case '"':
        *s += "\\\"";
        break;
      case '\\':
        *s += "\\\\";
        break;
      case '\b':
        *s += "\\b";
        break;
      case '\f':
        *s += "\\f";
        break;
      case '\n':
        *s += "\\n";
        break;
      case '\r':
        *s += "\\r";
        break;
      case '\t':
        *s += "\\t";
        break;
      default:
        if (static_cast<unsigned char>(c) < 0x20) {
          char b[8];
          std::snprintf(b, sizeof b, "\\u%04x", static_cast<unsigned>(c));
          *s += b;
        } else {
          *s += c;
        }
    }
  }
  *s += '"';
}

void JsonWriter::Comma() {
  if (!first_) s() += ',';
  first_ = false;
}

JsonWriter& JsonWriter::Begin() {
  Comma();
  s() += '{';
  first_ = true;
  return *this;
}

JsonWriter& JsonWriter::End() {
  s() += '}';
  first_ = false;
  return *this;
}

JsonWriter& JsonWriter::BeginArray() {
  Comma();
  s() += '[';
  first_ = true;
  return *this;
}

JsonWriter& JsonWriter::EndArray() {
  s() += ']';
  first_ = false;
  return *this;
}

JsonWriter& JsonWriter::Key(std::string_view k) {
  Comma();
  AppendJsonString(&s(), k);
  s() += ':';
  first_ = true;  // the value that follows takes no comma
  return *this;
}

JsonWriter& JsonWriter::Str(std::string_view v) {
  Comma();
  AppendJsonString(&s(), v);
  return *this;
}

namespace {

template <typename T>
void AppendInteger(std::string* s, T v) {
  char b[24];  // any 64-bit integer with its sign
  s->append(b, static_cast<size_t>(std::to_chars(b, b + sizeof b, v).ptr - b));
}

}  // namespace

JsonWriter& JsonWriter::Int(int64_t v) {
  Comma();
  AppendInteger(&s(), v);
  return *this;
}

JsonWriter& JsonWriter::Uint(uint64_t v) {
  Comma();
  AppendInteger(&s(), v);
  return *this;
}

JsonWriter& JsonWriter::Bool(bool v) {
  Comma();
  s() += v ? "true" : "false";
  return *this;
}

JsonWriter& JsonWriter::Number(double v) {
  Comma();
  AppendJsonNumber(&s(), v);
  return *this;
}

namespace {

constexpr int kFastDecimals = 15;  // 10^d exact as a double and as a uint64

// |v| rounded to `decimals` places as printf rounds it (to nearest), when a
// double product settles it: |v|·10^d = a has a relative error under 2^-53,
// so unless a's fraction lies within a·2^-52 of one half, a rounds to the same
// integer as the exact product. False (to_chars then) when it might not, when
// a is too large for an exact fraction, and for NaN and infinities.
bool AppendFixedFast(std::string* s, double v, int decimals) {
  static constexpr double kPow10[kFastDecimals + 1] = {
      1, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15};
  if (decimals < 0 || decimals > kFastDecimals) return false;
  const double a = std::fabs(v) * kPow10[decimals];
  if (!(a < 0x1p52)) return false;
  const double whole = std::floor(a), frac = a - whole;  // both exact below 2^52
  if (std::fabs(frac - 0.5) <= a * 0x1p-50) return false;
  const auto n = static_cast<uint64_t>(whole) + (frac > 0.5 ? 1 : 0);
  // n's digits, then the point put in: no division by 10^d.
  char digits[24];
  const auto len =
      static_cast<int>(std::to_chars(digits, digits + sizeof digits, n).ptr - digits);
  const int lead = std::max(len - decimals, 0), zeros = std::max(decimals - len, 0);
  char b[48];  // sign, 16 digits, point, 15 decimals
  char* p = b;
  if (std::signbit(v)) *p++ = '-';  // printf's "-0.0000" for a small negative too
  if (lead == 0) *p++ = '0';
  p = std::copy(digits, digits + lead, p);
  if (decimals > 0) {
    *p++ = '.';
    p = std::fill_n(p, zeros, '0');
    p = std::copy(digits + lead, digits + len, p);
  }
  s->append(b, static_cast<size_t>(p - b));
  return true;
}

}  // namespace

void AppendFixed(std::string* s, double v, int decimals) {
  if (AppendFixedFast(s, v, decimals)) return;
  // std::to_chars is printf's "%.*f" digit for digit (the standard defines it so)
  // and several times faster than glibc's snprintf, which was most of the cost
  // of a TENSOR line (20 numbers a frame). 512 bytes hold any double (309
  // digits before the point) with up to 190 decimals; the lines use at most 9.
  char b[512];
  const std::to_chars_result r =
      std::to_chars(b, b + sizeof b, v, std::chars_format::fixed, decimals);
  if (r.ec == std::errc()) {
    s->append(b, static_cast<size_t>(r.ptr - b));
  } else {
    *s += "null";
  }
}

JsonWriter& JsonWriter::Fixed(double v, int decimals) {
  Comma();
  AppendFixed(&s(), v, decimals);
  return *this;
}

JsonWriter& JsonWriter::Raw(std::string_view json) {
  Comma();
  s() += json;
  return *this;
}

}  // namespace tensorcal::rig
