// Google Benchmark of posture CSV reading
// (docs/performance.md#reading-posture-csv-files): the reader of formats/csv.h beside the
// reader it replaced (copied below verbatim as the baseline), on the same 100 000-posture
// text in the same run; bytes/s is the figure.
#include <benchmark/benchmark.h>

#include <charconv>
#include <cmath>
#include <map>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "formats/posture_csv.h"
#include "sim/scenario.h"

namespace tensorcal::formats {
namespace {

// ---- the baseline: formats/posture_csv.cc at ca4be90 ---------------------------
// One std::string per line and per cell, a std::map lookup per number.

using calib::kDeg;

const char* const kRequired[] = {"posture", "time_s",  "tmi_nT",  "s1_x_nT", "s1_y_nT",
                                 "s1_z_nT", "s2_x_nT", "s2_y_nT", "s2_z_nT", "s3_x_nT",
                                 "s3_y_nT", "s3_z_nT", "s4_x_nT", "s4_y_nT", "s4_z_nT"};
const char* const kRef[] = {"ref_x_nT", "ref_y_nT", "ref_z_nT"};
const char* const kAtt[] = {"roll_deg", "pitch_deg", "yaw_deg"};

std::string Trim(std::string_view s) {
  size_t a = 0, b = s.size();
  while (a < b && (s[a] == ' ' || s[a] == '\t' || s[a] == '\r')) ++a;
  while (b > a && (s[b - 1] == ' ' || s[b - 1] == '\t' || s[b - 1] == '\r')) --b;
  return std::string(s.substr(a, b - a));
}

std::vector<std::string> Split(const std::string& line) {
  std::vector<std::string> out;
  size_t start = 0;
  for (size_t i = 0; i <= line.size(); ++i) {
    if (i == line.size() || line[i] == ',') {
      out.push_back(Trim(std::string_view(line).substr(start, i - start)));
      start = i + 1;
    }
  }
  return out;
}

bool IsSdColumn(const std::string& h) {
  // s1_x_sd_nT … s4_z_sd_nT
  return h.size() == 10 && h[0] == 's' && h[1] >= '1' && h[1] <= '4' && h[2] == '_' &&
         (h[3] == 'x' || h[3] == 'y' || h[3] == 'z') && h.substr(4) == "_sd_nT";
}

Result<PostureFile> ParsePostureCsvBaseline(const std::string& text,
                                            const std::string& name) {
  PostureFile out;
  std::istringstream in(text);
  std::string line;
  int line_no = 0;
  std::vector<std::string> header;
  std::map<std::string, int> col;
  int header_line = 0;
  auto where = [&name](int ln, int c) {
    return name + ":" + std::to_string(ln) + (c > 0 ? ":" + std::to_string(c) : "") +
           ": ";
  };
  while (std::getline(in, line)) {
    ++line_no;
    if (line_no == 1 && line.rfind("\xEF\xBB\xBF", 0) == 0) line.erase(0, 3);  // BOM
    const std::string t = Trim(line);
    if (t.empty() || t[0] == '#') continue;
    const std::vector<std::string> cells = Split(t);
    if (header.empty()) {
      header = cells;
      header_line = line_no;
      for (size_t j = 0; j < header.size(); ++j) {
        if (col.count(header[j])) {
          return Error(where(line_no, int(j) + 1) + "column '" + header[j] +
                       "' appears twice");
        }
        col[header[j]] = static_cast<int>(j);
      }
      for (const char* r : kRequired) {
        if (!col.count(r)) {
          return Error(where(line_no, 0) + "missing required column '" + r + "'");
        }
      }
      for (size_t j = 0; j < header.size(); ++j) {
        const std::string& h = header[j];
        bool known = h == "temp_C" || IsSdColumn(h);
        for (const char* r : kRequired) known = known || h == r;
        for (const char* r : kRef) known = known || h == r;
        for (const char* r : kAtt) known = known || h == r;
        if (!known) {
          out.warnings.push_back(where(line_no, int(j) + 1) + "unknown column '" + h +
                                 "' ignored");
        }
      }
      continue;
    }
    if (cells.size() != header.size()) {
      return Error(where(line_no, 0) + "expected " + std::to_string(header.size()) +
                   " fields as in the header (line " + std::to_string(header_line) +
                   "), found " + std::to_string(cells.size()));
    }
    auto number = [&](const char* key) -> Result<double> {
      const int j = col.at(key);
      const std::string& cell = cells[j];
      double v = 0;
      const char* b = cell.data();
      const char* e = b + cell.size();
      const auto [ptr, ec] = std::from_chars(b, e, v);
      if (cell.empty() || ec != std::errc() || ptr != e) {
        return Error(where(line_no, j + 1) + "column '" + key + "': '" + cell +
                     "' is not a number");
      }
      if (!std::isfinite(v)) {
        return Error(where(line_no, j + 1) + "column '" + key + "': '" + cell +
                     "' is not finite");
      }
      return v;
    };
    auto optional3 = [&](const char* const keys[3],
                         double unit) -> Result<std::optional<calib::Vec3>> {
      if (!col.count(keys[0]) || !col.count(keys[1]) || !col.count(keys[2])) {
        return std::optional<calib::Vec3>();
      }
      calib::Vec3 v;
      for (int a = 0; a < 3; ++a) {
        Result<double> x = number(keys[a]);
        if (!x) return Error(x.error());
        v[a] = *x * unit;
      }
      return std::optional<calib::Vec3>(v);
    };
    calib::Posture p;
    Result<double> id = number("posture");
    if (!id) return Error(id.error());
    if (*id != std::floor(*id)) {
      return Error(where(line_no, col["posture"] + 1) + "column 'posture': '" +
                   cells[col["posture"]] + "' is not a whole number");
    }
    p.id = static_cast<int>(*id);
    Result<double> ts = number("time_s");
    if (!ts) return Error(ts.error());
    p.time_s = *ts;
    Result<double> tmi = number("tmi_nT");
    if (!tmi) return Error(tmi.error());
    if (!(*tmi > 0)) {
      return Error(where(line_no, col["tmi_nT"] + 1) +
                   "column 'tmi_nT': the total "
                   "field must be positive");
    }
    p.tmi = *tmi;
    for (int n = 0; n < calib::kSensors; ++n) {
      for (int a = 0; a < 3; ++a) {
        Result<double> v = number(kRequired[3 + 3 * n + a]);
        if (!v) return Error(v.error());
        p.raw[n][a] = *v;
      }
    }
    Result<std::optional<calib::Vec3>> ref = optional3(kRef, 1.0);
    if (!ref) return Error(ref.error());
    p.ref = *ref;
    Result<std::optional<calib::Vec3>> att = optional3(kAtt, kDeg);
    if (!att) return Error(att.error());
    p.attitude = *att;
    if (col.count("temp_C")) {
      Result<double> v = number("temp_C");
      if (!v) return Error(v.error());
      p.temp_c = *v;
    }
    out.postures.push_back(std::move(p));
  }
  if (header.empty()) return Error(name + ": no header row (the file is empty)");
  return out;
}

// ---- the benches ------------------------------------------------------------------

// What `tensorcal simulate` writes for 100 000 random postures (with ref_* and
// angles), made once.
const std::string& PlainText() {
  static const std::string text = [] {
    sim::Scenario s;
    s.plan = {{sim::PlanStep::Kind::kRandom, 'z', 0, 100000, calib::Vec3::Zero()}};
    return FormatPostureCsv(sim::Simulate(s, 1).postures, "bench");
  }();
  return text;
}

// The same postures as a spreadsheet saves them: BOM, every field quoted, ';', CRLF.
const std::string& SpreadsheetText() {
  static const std::string text = [] {
    std::string out = "\xEF\xBB\xBF";
    std::istringstream in(PlainText());
    for (std::string line; std::getline(in, line);) {
      if (line[0] == '#') continue;
      out += '"';
      for (char c : line) out += c == ',' ? std::string("\";\"") : std::string(1, c);
      out += "\"\r\n";
    }
    return out;
  }();
  return text;
}

template <typename Parse>
void Run(benchmark::State& state, const std::string& text, Parse parse) {
  size_t postures = 0;
  for (auto _ : state) {
    Result<PostureFile> f = parse(text, "bench.csv");
    if (!f) {
      state.SkipWithError(f.error().c_str());
      return;
    }
    postures = f->postures.size();
    benchmark::DoNotOptimize(f->postures.data());
  }
  state.SetBytesProcessed(static_cast<int64_t>(state.iterations() * text.size()));
  state.counters["postures"] = static_cast<double>(postures);
  state.counters["MB"] = static_cast<double>(text.size()) / 1e6;
}

void BM_PostureCsvBaseline(benchmark::State& state) {
  Run(state, PlainText(), ParsePostureCsvBaseline);
}
void BM_PostureCsv(benchmark::State& state) {
  Run(state, PlainText(),
      [](const std::string& t, const std::string& n) { return ParsePostureCsv(t, n); });
}
void BM_PostureCsvSpreadsheet(benchmark::State& state) {
  Run(state, SpreadsheetText(),
      [](const std::string& t, const std::string& n) { return ParsePostureCsv(t, n); });
}
BENCHMARK(BM_PostureCsvBaseline)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_PostureCsv)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_PostureCsvSpreadsheet)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace tensorcal::formats

BENCHMARK_MAIN();
