// The posture-set CSV of SPEC §9.1.
#include "formats/posture_csv.h"

#include <charconv>
#include <cmath>
#include <cstdio>
#include <map>
#include <optional>
#include <sstream>

#include "formats/atomic_file.h"

namespace tensorcal::formats {
namespace {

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

}  // namespace

Result<PostureFile> ParsePostureCsv(const std::string& text, const std::string& name) {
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

Result<PostureFile> ReadPostureCsv(const std::string& path) {
  Result<std::string> text = ReadFile(path);
  if (!text) return Error(text.error());
  return ParsePostureCsv(*text, path);
}

std::string FormatPostureCsv(const calib::PostureSet& postures,
                             const std::string& comment) {
  bool ref = !postures.empty(), att = !postures.empty(), temp = !postures.empty();
  for (const calib::Posture& p : postures) {
    ref = ref && p.ref.has_value();
    att = att && p.attitude.has_value();
    temp = temp && p.temp_c.has_value();
  }
  std::string out;
  if (!comment.empty()) {
    std::istringstream in(comment);
    std::string l;
    while (std::getline(in, l)) out += "# " + l + "\n";
  }
  for (size_t j = 0; j < std::size(kRequired); ++j)
    out += (j ? "," : "") + std::string(kRequired[j]);
  if (ref) out += ",ref_x_nT,ref_y_nT,ref_z_nT";
  if (att) out += ",roll_deg,pitch_deg,yaw_deg";
  if (temp) out += ",temp_C";
  out += "\n";
  char buf[64];
  auto num = [&](double v) {
    std::snprintf(buf, sizeof buf, ",%.6f", v);
    out += buf;
  };
  for (const calib::Posture& p : postures) {
    out += std::to_string(p.id);
    num(p.time_s);
    num(p.tmi);
    for (const auto& r : p.raw) {
      num(r.x());
      num(r.y());
      num(r.z());
    }
    if (ref) {
      for (int a = 0; a < 3; ++a) num((*p.ref)[a]);
    }
    if (att) {
      for (int a = 0; a < 3; ++a) num((*p.attitude)[a] / kDeg);
    }
    if (temp) num(*p.temp_c);
    out += "\n";
  }
  return out;
}

}  // namespace tensorcal::formats
