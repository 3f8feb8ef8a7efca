// JsonWriter: the one way stream lines are built.
#include "rig/json_writer.h"

#include <cstdio>
#include <nlohmann/json.hpp>

namespace tensorcal::rig {

void AppendJsonNumber(std::string* s, double v) {
  // nlohmann's Grisu2 is not always the shortest round trip (3.1938506563432883e+17
  // where std::to_chars gives 16 digits), so its bytes come from nlohmann itself;
  // only the CALIBRATION line uses it, never the per-frame path.
  *s += nlohmann::json(v).dump();
}

void AppendJsonString(std::string* s, std::string_view v) {
  *s += '"';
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

JsonWriter& JsonWriter::Fixed(double v, int decimals) {
  Comma();
  char b[48];
  std::snprintf(b, sizeof b, "%.*f", decimals, v);
  s_ += b;
  return *this;
}

JsonWriter& JsonWriter::Raw(std::string_view json) {
  Comma();
  s_ += json;
  return *this;
}

}  // namespace tensorcal::rig
