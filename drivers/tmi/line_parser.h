// Total-field magnetometer lines (docs/protocols.md#magnetometer): framing and parsing,
// no I/O.
//
//   LineFramer framer;                       // bytes in, whole lines out
//   for (const std::string& l : framer.Feed(bytes)) {
//     TmiParse p = parser.Parse(l);         // a reading, or why not
//   }
//
// The framer resynchronises after garbage: a line longer than max_line is
// dropped up to its end, and so is the first, possibly torn, line after Reset().
#pragma once

#include <cstddef>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "common/result.h"

namespace tensorcal::drivers::tmi {

enum class LineFormat {
  kGsm19,  // "hhmmss.s  FFFFF.FF QQ": time, field nT, quality 00-99
  kG882,   // "$nnnnn.nnn,ssss": field nT, signal strength
  kRegex,  // a user regular expression with named groups field, quality, time
};

// The one mapping between a format's name in configs and options and its
// value: gsm19, g882, regex. Anything else is nullopt (an error to report).
const std::vector<std::pair<std::string, LineFormat>>& LineFormatNames();
std::optional<LineFormat> ParseLineFormat(std::string_view name);

struct ParserOptions {
  LineFormat format = LineFormat::kGsm19;
  // kRegex: PCRE2 syntax; group (?<field>…) is required, (?<quality>…) and
  // (?<time>…) (hhmmss[.s]) are optional.
  std::string regex;
  // Readings whose quality (GSM-19 QQ, G-882 ssss, regex quality) is below this
  // are dropped and counted.
  int min_quality = 0;
  // Plausible field range, nT: anything outside is a garbled line.
  double min_field_nT = 15000;
  double max_field_nT = 120000;

  bool IsValid(std::string* error) const;
};

struct ParsedLine {
  double field_nT = 0;
  int quality = -1;                   // -1 when the format has none
  std::optional<double> device_time;  // seconds of the day, from hhmmss.s
};

enum class ParseOutcome { kReading, kLowQuality, kGarbage };

struct TmiParse {
  ParseOutcome outcome = ParseOutcome::kGarbage;
  ParsedLine line;
  std::string why;  // for kGarbage and kLowQuality
};

class LineParser {
 public:
  // Compiles the options (the user regex); the error names the regex offset.
  static Result<std::unique_ptr<LineParser>> Create(const ParserOptions& options);
  ~LineParser();
  TmiParse Parse(std::string_view line) const;

 private:
  LineParser(ParserOptions o, void* code) : options_(std::move(o)), code_(code) {}
  // format = "regex": the reading of a line into *out, or why it is none.
  std::string ParseRegex(std::string_view line, ParsedLine* out) const;
  ParserOptions options_;
  void* code_;  // pcre2_code* for kRegex
  int field_group_ = -1, quality_group_ = -1, time_group_ = -1;
};

class LineFramer {
 public:
  explicit LineFramer(size_t max_line = 256) : max_line_(max_line) {}
  // Appends bytes; returns the complete lines (without CR/LF, NULs dropped).
  std::vector<std::string> Feed(std::string_view bytes);
  // After a reconnect or a gap the next partial line is untrustworthy.
  void Reset() {
    partial_.clear();
    skipping_ = true;
  }
  size_t overlong() const { return overlong_; }

 private:
  size_t max_line_;
  std::string partial_;
  bool skipping_ = false;
  size_t overlong_ = 0;
};

}  // namespace tensorcal::drivers::tmi
