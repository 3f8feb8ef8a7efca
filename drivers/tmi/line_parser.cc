// Total-field magnetometer lines: framing and parsing.
#define PCRE2_CODE_UNIT_WIDTH 8
#include "drivers/tmi/line_parser.h"

#include <pcre2.h>

#include <charconv>
#include <cmath>

namespace tensorcal::drivers::tmi {
namespace {

std::optional<double> Number(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '+')) s.remove_prefix(1);
  while (!s.empty() && s.back() == ' ') s.remove_suffix(1);
  double v = 0;
  const auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (s.empty() || ec != std::errc() || p != s.data() + s.size() || !std::isfinite(v)) {
    return std::nullopt;
  }
  return v;
}

// "hhmmss" or "hhmmss.s" → seconds of the day.
std::optional<double> DayTime(std::string_view s) {
  if (s.size() < 6) return std::nullopt;
  for (int k = 0; k < 6; ++k) {
    if (s[k] < '0' || s[k] > '9') return std::nullopt;
  }
  const int hh = (s[0] - '0') * 10 + (s[1] - '0');
  const int mm = (s[2] - '0') * 10 + (s[3] - '0');
  double ss = (s[4] - '0') * 10 + (s[5] - '0');
  if (s.size() > 6) {
    const auto frac = Number(std::string("0") + std::string(s.substr(6)));
    if (!frac || s[6] != '.') return std::nullopt;
    ss += *frac;
  }
  if (hh > 23 || mm > 59 || ss >= 61) return std::nullopt;
  return hh * 3600.0 + mm * 60.0 + ss;
}

std::vector<std::string_view> Fields(std::string_view s) {
  std::vector<std::string_view> out;
  size_t i = 0;
  while (i < s.size()) {
    while (i < s.size() && (s[i] == ' ' || s[i] == '\t')) ++i;
    const size_t start = i;
    while (i < s.size() && s[i] != ' ' && s[i] != '\t') ++i;
    if (i > start) out.push_back(s.substr(start, i - start));
  }
  return out;
}

}  // namespace

const std::vector<std::pair<std::string, LineFormat>>& LineFormatNames() {
  static const std::vector<std::pair<std::string, LineFormat>> names = {
      {"gsm19", LineFormat::kGsm19},
      {"g882", LineFormat::kG882},
      {"regex", LineFormat::kRegex}};
  return names;
}

std::optional<LineFormat> ParseLineFormat(std::string_view name) {
  for (const auto& [n, f] : LineFormatNames())
    if (n == name) return f;
  return std::nullopt;
}

bool ParserOptions::IsValid(std::string* error) const {
  if (format == LineFormat::kRegex && regex.empty()) {
    *error = "format \"regex\" needs a regex with a (?<field>...) group";
    return false;
  }
  if (!(min_field_nT < max_field_nT)) {
    *error = "min_field_nT must be below max_field_nT";
    return false;
  }
  return true;
}

Result<std::unique_ptr<LineParser>> LineParser::Create(const ParserOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) return Error(why);
  pcre2_code* code = nullptr;
  if (options.format == LineFormat::kRegex) {
    int err = 0;
    PCRE2_SIZE offset = 0;
    code = pcre2_compile(reinterpret_cast<PCRE2_SPTR>(options.regex.data()),
                         options.regex.size(), 0, &err, &offset, nullptr);
    if (!code) {
      PCRE2_UCHAR msg[256];
      pcre2_get_error_message(err, msg, sizeof msg);
      return Error("regex at offset " + std::to_string(offset) + ": " +
                   reinterpret_cast<const char*>(msg));
    }
  }
  std::unique_ptr<LineParser> p(new LineParser(options, code));
  if (code) {
    p->field_group_ =
        pcre2_substring_number_from_name(code, reinterpret_cast<PCRE2_SPTR>("field"));
    p->quality_group_ =
        pcre2_substring_number_from_name(code, reinterpret_cast<PCRE2_SPTR>("quality"));
    p->time_group_ =
        pcre2_substring_number_from_name(code, reinterpret_cast<PCRE2_SPTR>("time"));
    if (p->field_group_ < 0) return Error("regex has no (?<field>...) group");
  }
  return p;
}

LineParser::~LineParser() {
  if (code_) pcre2_code_free(static_cast<pcre2_code*>(code_));
}

namespace {

// One format each: the reading of a line into *out, or why it is none ("" : a
// reading).
std::string ParseGsm19(std::string_view line, ParsedLine* out) {
  const auto f = Fields(line);
  if (f.size() != 3) return "expected 'hhmmss.s FFFFF.FF QQ'";
  const auto t = DayTime(f[0]);
  const auto v = Number(f[1]);
  const auto q = Number(f[2]);
  if (!t) return "bad time '" + std::string(f[0]) + "'";
  if (!v) return "bad field '" + std::string(f[1]) + "'";
  if (!q || *q != std::floor(*q) || *q < 0 || *q > 99 || f[2].size() > 2) {
    return "bad quality '" + std::string(f[2]) + "'";
  }
  *out = {*v, static_cast<int>(*q), *t};
  return "";
}

std::string ParseG882(std::string_view line, ParsedLine* out) {
  if (line.empty() || line[0] != '$') return "expected '$nnnnn.nnn,ssss'";
  const size_t comma = line.find(',');
  if (comma == std::string_view::npos) return "expected '$nnnnn.nnn,ssss'";
  const auto v = Number(line.substr(1, comma - 1));
  const auto q = Number(line.substr(comma + 1));
  if (!v) return "bad field";
  if (!q || *q != std::floor(*q) || *q < 0 || *q > 1e6) return "bad signal strength";
  *out = {*v, static_cast<int>(*q), std::nullopt};
  return "";
}

// The groups of a regex's match, as text: field, and quality and time if any.
std::string ParseGroups(std::optional<std::string_view> fs,
                        std::optional<std::string_view> qs,
                        std::optional<std::string_view> ts, ParsedLine* out) {
  const auto v = fs ? Number(*fs) : std::nullopt;
  if (!v) return "bad field";
  out->field_nT = *v;
  if (qs) {
    const auto q = Number(*qs);
    if (!q || *q != std::floor(*q) || *q < 0 || *q > 1e6) return "bad quality";
    out->quality = static_cast<int>(*q);
  }
  if (ts) {
    out->device_time = DayTime(*ts);
    if (!out->device_time) return "bad time";
  }
  return "";
}

}  // namespace

std::string LineParser::ParseRegex(std::string_view line, ParsedLine* out) const {
  auto* code = static_cast<pcre2_code*>(code_);
  pcre2_match_data* md = pcre2_match_data_create_from_pattern(code, nullptr);
  const int rc = pcre2_match(code, reinterpret_cast<PCRE2_SPTR>(line.data()), line.size(),
                             0, 0, md, nullptr);
  if (rc < 0) {
    pcre2_match_data_free(md);
    return "does not match the regex";
  }
  const PCRE2_SIZE* ov = pcre2_get_ovector_pointer(md);
  auto group = [&](int g) -> std::optional<std::string_view> {
    if (g < 0 || ov[2 * g] == PCRE2_UNSET) return std::nullopt;
    return line.substr(ov[2 * g], ov[2 * g + 1] - ov[2 * g]);
  };
  const auto fs = group(field_group_);
  const auto qs = group(quality_group_);
  const auto ts = group(time_group_);
  pcre2_match_data_free(md);
  return ParseGroups(fs, qs, ts, out);
}

TmiParse LineParser::Parse(std::string_view line) const {
  TmiParse r;
  auto garbage = [&r](std::string why) {
    r.outcome = ParseOutcome::kGarbage;
    r.why = std::move(why);
    return r;
  };
  std::string why;
  switch (options_.format) {
    case LineFormat::kGsm19:
      why = ParseGsm19(line, &r.line);
      break;
    case LineFormat::kG882:
      why = ParseG882(line, &r.line);
      break;
    case LineFormat::kRegex:
      why = ParseRegex(line, &r.line);
      break;
  }
  if (!why.empty()) return garbage(std::move(why));
  if (!(r.line.field_nT >= options_.min_field_nT &&
        r.line.field_nT <= options_.max_field_nT)) {
    return garbage("field outside the plausible range");
  }
  if (r.line.quality >= 0 && r.line.quality < options_.min_quality) {
    r.outcome = ParseOutcome::kLowQuality;
    r.why = "quality " + std::to_string(r.line.quality) + " below " +
            std::to_string(options_.min_quality);
    return r;
  }
  r.outcome = ParseOutcome::kReading;
  return r;
}

std::vector<std::string> LineFramer::Feed(std::string_view bytes) {
  std::vector<std::string> lines;
  for (char c : bytes) {
    if (c == '\n' || c == '\r') {
      if (!skipping_ && !partial_.empty()) lines.push_back(partial_);
      partial_.clear();
      skipping_ = false;
      continue;
    }
    if (c == '\0') continue;
    if (skipping_) continue;
    if (partial_.size() >= max_line_) {
      ++overlong_;  // garbage or a lost line end: drop up to the next one
      partial_.clear();
      skipping_ = true;
      continue;
    }
    partial_ += c;
  }
  return lines;
}

}  // namespace tensorcal::drivers::tmi
