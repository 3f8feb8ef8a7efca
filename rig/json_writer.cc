// JsonWriter: the one way stream lines are built.
#include "rig/json_writer.h"

#include <algorithm>
#include <charconv>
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
  if (std::none_of(v.begin(), v.end(), NeedsEscape)) {  // keys, ids, times: one append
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
  if (!first_) s_ += ',';
  first_ = false;
}

JsonWriter& JsonWriter::Begin() {
  Comma();
  s_ += '{';
  first_ = true;
  return *this;
}

JsonWriter& JsonWriter::End() {
  s_ += '}';
  first_ = false;
  return *this;
}

JsonWriter& JsonWriter::BeginArray() {
  Comma();
  s_ += '[';
  first_ = true;
  return *this;
}

JsonWriter& JsonWriter::EndArray() {
  s_ += ']';
  first_ = false;
  return *this;
}

JsonWriter& JsonWriter::Key(std::string_view k) {
  Comma();
  AppendJsonString(&s_, k);
  s_ += ':';
  first_ = true;  // the value that follows takes no comma
  return *this;
}

JsonWriter& JsonWriter::Str(std::string_view v) {
  Comma();
  AppendJsonString(&s_, v);
  return *this;
}

JsonWriter& JsonWriter::Int(int64_t v) {
  Comma();
  s_ += std::to_string(v);
  return *this;
}

JsonWriter& JsonWriter::Uint(uint64_t v) {
  Comma();
  s_ += std::to_string(v);
  return *this;
}

JsonWriter& JsonWriter::Bool(bool v) {
  Comma();
  s_ += v ? "true" : "false";
  return *this;
}

JsonWriter& JsonWriter::Number(double v) {
  Comma();
  AppendJsonNumber(&s_, v);
  return *this;
}

void AppendFixed(std::string* s, double v, int decimals) {
  // std::to_chars is printf's "%.*f" digit for digit (the standard defines it so)
  // and several times faster than glibc's snprintf, which was most of the cost
  // of a TENSOR line (20 numbers a frame). 512 bytes hold any double (309
  // digits before the point) with up to 190 decimals; the lines use at most 9.
  char b[512];
  const std::to_chars_result r =
      std::to_chars(b, b + sizeof b, v, std::chars_format::fixed, decimals);
  if (r.ec == std::errc()) {
    s->append(b, r.ptr);
  } else {
    *s += "null";
  }
}

JsonWriter& JsonWriter::Fixed(double v, int decimals) {
  Comma();
  AppendFixed(&s_, v, decimals);
  return *this;
}

JsonWriter& JsonWriter::Raw(std::string_view json) {
  Comma();
  s_ += json;
  return *this;
}

}  // namespace tensorcal::rig
