// JsonWriter: the one way every stream line is built (one formatter per line
// class in rig/lines.h uses it), appending to a string without a DOM.
//
//   JsonWriter w;
//   w.Begin().Key("class").Str("TMI").Key("field").Fixed(48484.12, 3).End();
//   send(w.text());   // {"class":"TMI","field":48484.120}
//
// Number() writes a double as nlohmann::json::dump() does (round-trip digits,
// "5.0" for a whole number, an exponent outside 1e-4..1e15, "null" when not
// finite), so lines once built with nlohmann keep their bytes. Fixed() is printf's
// "%.Nf", the stream's format for measured values. Strings are escaped as nlohmann does.
//
// The common mistake: forgetting that Key() needs a value after it; the writer
// does not check the structure (it is on the per-frame path), the tests do.
#pragma once

#include <cstdint>
#include <string>
#include <string_view>

namespace tensorcal::rig {

class JsonWriter {
 public:
  JsonWriter() = default;
  // Appends to *out instead of a string of its own (text() is then *out, and
  // Take() empties it): a line goes straight into the caller's buffer.
  explicit JsonWriter(std::string* out) : out_(out) {}
  JsonWriter& Begin();  // {
  JsonWriter& End();    // }
  JsonWriter& BeginArray();
  JsonWriter& EndArray();
  JsonWriter& Key(std::string_view k);
  JsonWriter& Str(std::string_view v);
  JsonWriter& Int(int64_t v);
  JsonWriter& Uint(uint64_t v);
  JsonWriter& Bool(bool v);
  JsonWriter& Number(double v);
  JsonWriter& Fixed(double v, int decimals);
  // A value that is already JSON text (a nested object built elsewhere).
  JsonWriter& Raw(std::string_view json);
  // Room for n bytes, so a line of known size is built without regrowing.
  JsonWriter& Reserve(size_t n) {
    s().reserve(s().size() + n);
    return *this;
  }
  const std::string& text() const { return out_ ? *out_ : own_; }
  std::string Take() { return std::move(s()); }

 private:
  void Comma();  // before a value or key that is not the first of its container
  std::string& s() { return out_ ? *out_ : own_; }
  std::string own_;
  std::string* out_ = nullptr;  // set: the caller's string, appended to
  bool first_ = true;           // nothing written yet in the innermost container
};

// A double as nlohmann::json::dump() writes it ("null" when not finite).
void AppendJsonNumber(std::string* s, double v);
// A string with quotes, escaped as nlohmann::json::dump() does.
void AppendJsonString(std::string* s, std::string_view v);
// printf's "%.*f" (JsonWriter::Fixed; the tensor CSV's columns).
void AppendFixed(std::string* s, double v, int decimals);

}  // namespace tensorcal::rig
