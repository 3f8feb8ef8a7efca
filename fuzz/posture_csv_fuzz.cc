// libFuzzer target: the CSV tokenizer and the posture reader must survive any
// bytes, the tokenizer must read back what it re-quotes, and what the reader
// accepts must be finite and survive a write and a read.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "formats/csv.h"
#include "formats/posture_csv.h"

using namespace tensorcal::formats;

namespace {

std::vector<std::vector<std::string>> Records(std::string_view text, char sep, bool* ok) {
  CsvReader csv(text, "fuzz.csv", {.separator = sep});
  std::vector<std::vector<std::string>> out;
  for (;;) {
    auto more = csv.Next();
    if (!more) {
      *ok = false;
      if (more.error().rfind("fuzz.csv:", 0) != 0) __builtin_trap();  // names the file
      return out;
    }
    if (!*more) return out;
    out.emplace_back(csv.fields().begin(), csv.fields().end());
  }
}

// Every field quoted, quotes doubled: the tokenizer must read back the same fields.
std::string Quote(const std::vector<std::vector<std::string>>& records, char sep) {
  std::string out;
  for (const auto& r : records) {
    for (size_t j = 0; j < r.size(); ++j) {
      if (j) out += sep;
      out += '"';
      for (char c : r[j]) out += c == '"' ? std::string("\"\"") : std::string(1, c);
      out += '"';
    }
    out += "\r\n";
  }
  return out;
}

void CheckPostures(std::string_view text) {
  const auto f = ParsePostureCsv(text, "fuzz.csv");
  if (!f) {
    if (f.error().rfind("fuzz.csv", 0) != 0) __builtin_trap();
    return;
  }
  for (const auto& p : f->postures) {
    if (!(p.tmi > 0) || !std::isfinite(p.tmi) || !std::isfinite(p.time_s))
      __builtin_trap();
    for (const auto& r : p.raw) {
      if (!r.allFinite()) __builtin_trap();
    }
  }
  // The writer's %.6f turns a total field under 5e-7 nT into 0, which is refused.
  for (const auto& p : f->postures) {
    if (p.tmi < 1e-6) return;
  }
  const auto again = ParsePostureCsv(FormatPostureCsv(f->postures), "again.csv");
  if (!again || again->postures.size() != f->postures.size()) __builtin_trap();
  for (size_t k = 0; k < f->postures.size(); ++k) {
    if (again->postures[k].id != f->postures[k].id) __builtin_trap();
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  const char sep = DetectSeparator(text);
  bool ok = true;
  const auto first = Records(text, sep, &ok);
  if (ok) {
    bool ok2 = true;
    const auto second = Records(Quote(first, sep), sep, &ok2);
    if (!ok2 || second != first) __builtin_trap();
  }
  CheckPostures(text);
  return 0;
}
