// The posture-set CSV (docs/formats.md#posture-csv).
#include "formats/posture_csv.h"

#include <sys/mman.h>

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <optional>
#include <sstream>

#include "formats/atomic_file.h"
#include "formats/csv.h"

namespace tensorcal::formats {
namespace {

// 100 000 postures are 20 MB of fresh heap: first touched 4 kB at a time, that is
// 5 000 page faults (≈ 9 µs each on a virtual machine,
// docs/performance.md#reading-posture-csv-files). Transparent huge pages on it (when the
// kernel's THP mode is "madvise", as on the development machine, or "always") make that
// ten. A hint: where it fails nothing changes.
void AdviseHugePages(void* p, size_t bytes) {
  constexpr uintptr_t kHuge = uintptr_t{2} << 20;
  const uintptr_t at = reinterpret_cast<uintptr_t>(p);
  const uintptr_t a = (at + kHuge - 1) & ~(kHuge - 1), e = (at + bytes) & ~(kHuge - 1);
  if (e > a) madvise(reinterpret_cast<void*>(a), e - a, MADV_HUGEPAGE);
}

using calib::kDeg;

const char* const kRequired[] = {"posture", "time_s",  "tmi_nT",  "s1_x_nT", "s1_y_nT",
                                 "s1_z_nT", "s2_x_nT", "s2_y_nT", "s2_z_nT", "s3_x_nT",
                                 "s3_y_nT", "s3_z_nT", "s4_x_nT", "s4_y_nT", "s4_z_nT"};
const char* const kRef[] = {"ref_x_nT", "ref_y_nT", "ref_z_nT"};
const char* const kAtt[] = {"roll_deg", "pitch_deg", "yaw_deg"};
const char* const kHeadTemp[] = {"s1_temp_C", "s2_temp_C", "s3_temp_C", "s4_temp_C"};

constexpr int kNoColumn = -1;

// Where each known column is in the header (0-based), kNoColumn when absent.
struct Columns {
  std::array<int, std::size(kRequired)> required{};
  std::array<int, 3> ref{kNoColumn, kNoColumn, kNoColumn};
  std::array<int, 3> att{kNoColumn, kNoColumn, kNoColumn};
  int temp = kNoColumn;
  std::array<int, calib::kSensors> head_temp{kNoColumn, kNoColumn, kNoColumn, kNoColumn};
  size_t count = 0;
  int line = 0;
};

bool IsSdColumn(std::string_view h) {
  // s1_x_sd_nT … s4_z_sd_nT
  return h.size() == 10 && h[0] == 's' && h[1] >= '1' && h[1] <= '4' && h[2] == '_' &&
         (h[3] == 'x' || h[3] == 'y' || h[3] == 'z') && h.substr(4) == "_sd_nT";
}

// Finds `key` among `names` and records header column j in `slot`.
template <size_t N>
bool Place(std::string_view h, const char* const (&names)[N], std::array<int, N>* slots,
           int j) {
  for (size_t k = 0; k < N; ++k) {
    if (h == names[k]) {
      (*slots)[k] = j;
      return true;
    }
  }
  return false;
}

Result<Columns> ReadHeader(const CsvReader& csv, char separator,
                           std::vector<std::string>* warnings) {
  Columns c;
  c.required.fill(kNoColumn);
  const std::vector<std::string_view>& h = csv.fields();
  c.count = h.size();
  c.line = csv.line();
  for (size_t j = 0; j < h.size(); ++j) {
    for (size_t k = 0; k < j; ++k) {
      if (h[k] == h[j]) {
        return Error(csv.Where(int(j) + 1) + "column '" + std::string(h[j]) +
                     "' appears twice");
      }
    }
    const int col = static_cast<int>(j);
    const bool known = Place(h[j], kRequired, &c.required, col) ||
                       Place(h[j], kRef, &c.ref, col) || Place(h[j], kAtt, &c.att, col) ||
                       Place(h[j], kHeadTemp, &c.head_temp, col) || h[j] == "temp_C" ||
                       IsSdColumn(h[j]);
    if (h[j] == "temp_C") c.temp = col;
    if (!known) {
      warnings->push_back(csv.Where(col + 1) + "unknown column '" + std::string(h[j]) +
                          "' ignored");
    }
  }
  for (size_t k = 0; k < std::size(kRequired); ++k) {
    if (c.required[k] == kNoColumn) {
      const std::string how =
          separator == ','
              ? ""
              : " (the header was read as " + SeparatorName(separator) + "-separated)";
      return Error(csv.Where(0) + "missing required column '" + kRequired[k] + "'" + how);
    }
  }
  // Per-head temperatures come as all four heads or none: a head without one
  // would silently take another's.
  const auto heads = std::count(c.head_temp.begin(), c.head_temp.end(), kNoColumn);
  if (heads != 0 && heads != calib::kSensors) {
    for (int n = 0; n < calib::kSensors; ++n) {
      if (c.head_temp[n] == kNoColumn) {
        return Error(csv.Where(0) + "column '" + kHeadTemp[n] +
                     "' is missing: per-head temperatures need all of s1_temp_C … "
                     "s4_temp_C");
      }
    }
  }
  return c;
}

// The number in field j of the current record; the error names file, line, column.
Result<double> Number(const CsvReader& csv, int j, const char* key) {
  const std::string_view cell = csv.fields()[j];
  const char* b = cell.data();
  const char* e = b + cell.size();
  if (b != e && *b == '+') ++b;  // spreadsheets may write an explicit sign
  double v = 0;
  const auto [ptr, ec] = std::from_chars(b, e, v);
  if (cell.empty() || ec != std::errc() || ptr != e) {
    const std::string why =
        cell.find(',') != std::string_view::npos && std::from_chars(b, e, v).ptr != b
            ? "' uses ',' as the decimal separator: save the file "
              "with '.' as the decimal separator"
            : "' is not a number";
    return Error(csv.Where(j + 1) + "column '" + key + "': '" + std::string(cell) + why);
  }
  if (!std::isfinite(v)) {
    return Error(csv.Where(j + 1) + "column '" + key + "': '" + std::string(cell) +
                 "' is not finite");
  }
  return v;
}

// Three optional columns as a vector times `unit`, or nullopt when one is absent.
Result<std::optional<calib::Vec3>> Optional3(const CsvReader& csv,
                                             const std::array<int, 3>& cols,
                                             const char* const (&keys)[3], double unit) {
  if (cols[0] == kNoColumn || cols[1] == kNoColumn || cols[2] == kNoColumn) {
    return std::optional<calib::Vec3>();
  }
  calib::Vec3 v;
  for (int a = 0; a < 3; ++a) {
    Result<double> x = Number(csv, cols[a], keys[a]);
    if (!x) return Error(x.error());
    v[a] = *x * unit;
  }
  return std::optional<calib::Vec3>(v);
}

Result<calib::Posture> ReadRow(const CsvReader& csv, const Columns& c) {
  if (csv.fields().size() != c.count) {
    return Error(csv.Where(0) + "expected " + std::to_string(c.count) +
                 " fields as in the header (line " + std::to_string(c.line) +
                 "), found " + std::to_string(csv.fields().size()));
  }
  double v[std::size(kRequired)];
  for (size_t k = 0; k < std::size(kRequired); ++k) {
    Result<double> x = Number(csv, c.required[k], kRequired[k]);
    if (!x) return Error(x.error());
    v[k] = *x;
  }
  const int id_col = c.required[0], tmi_col = c.required[2];
  if (v[0] != std::floor(v[0]) || std::abs(v[0]) > 2e9) {
    return Error(
        csv.Where(id_col + 1) + "column 'posture': '" +
        std::string(csv.fields()[id_col]) +
        (v[0] == std::floor(v[0]) ? "' is out of range" : "' is not a whole number"));
  }
  if (!(v[2] > 0)) {
    return Error(csv.Where(tmi_col + 1) +
                 "column 'tmi_nT': the total field must be positive");
  }
  calib::Posture p;
  p.id = static_cast<int>(v[0]);
  p.time_s = v[1];
  p.tmi = v[2];
  for (int n = 0; n < calib::kSensors; ++n) {
    p.raw[n] = calib::Vec3(v[3 + 3 * n], v[4 + 3 * n], v[5 + 3 * n]);
  }
  Result<std::optional<calib::Vec3>> ref = Optional3(csv, c.ref, kRef, 1.0);
  if (!ref) return Error(ref.error());
  p.ref = *ref;
  Result<std::optional<calib::Vec3>> att = Optional3(csv, c.att, kAtt, kDeg);
  if (!att) return Error(att.error());
  p.attitude = *att;
  if (c.temp != kNoColumn) {
    Result<double> t = Number(csv, c.temp, "temp_C");
    if (!t) return Error(t.error());
    p.temp_c = *t;
  }
  if (c.head_temp[0] != kNoColumn) {
    std::array<double, calib::kSensors> head;
    for (int n = 0; n < calib::kSensors; ++n) {
      Result<double> t = Number(csv, c.head_temp[n], kHeadTemp[n]);
      if (!t) return Error(t.error());
      head[n] = *t;
    }
    p.head_temp_c = head;
    if (!p.temp_c) p.temp_c = calib::MeanHeadTemp(head);  // unless temp_C was given
  }
  return p;
}

}  // namespace

Result<PostureFile> ParsePostureCsv(std::string_view text, const std::string& name) {
  PostureFile out;
  const char separator = DetectSeparator(text);
  CsvReader csv(text, name, {.separator = separator});
  Result<bool> more = csv.Next();
  if (!more) return Error(more.error());
  if (!*more) return Error(name + ": no header row (the file is empty)");
  Result<Columns> cols = ReadHeader(csv, separator, &out.warnings);
  if (!cols) return Error(cols.error());
  // One line per posture, nearly always: one allocation instead of ~17.
  out.postures.reserve(static_cast<size_t>(std::count(text.begin(), text.end(), '\n')));
  AdviseHugePages(out.postures.data(), out.postures.capacity() * sizeof(calib::Posture));
  for (;;) {
    more = csv.Next();
    if (!more) return Error(more.error());
    if (!*more) break;
    Result<calib::Posture> p = ReadRow(csv, *cols);
    if (!p) return Error(p.error());
    out.postures.push_back(std::move(*p));
  }
  return out;
}

Result<PostureFile> ReadPostureCsv(const std::string& path) {
  Result<MappedFile> file = MappedFile::Open(path);
  if (!file) return Error(file.error());
  return ParsePostureCsv(file->text(), path);
}

std::string FormatPostureCsv(const calib::PostureSet& postures,
                             const std::string& comment) {
  bool ref = !postures.empty(), att = !postures.empty(), temp = !postures.empty();
  bool heads = !postures.empty();
  for (const calib::Posture& p : postures) {
    ref = ref && p.ref.has_value();
    att = att && p.attitude.has_value();
    temp = temp && p.temp_c.has_value();
    heads = heads && p.head_temp_c.has_value();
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
  if (heads) out += ",s1_temp_C,s2_temp_C,s3_temp_C,s4_temp_C";
  out += "\n";
  char buf[400];  // %.6f of the largest double is 316 characters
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
    if (heads) {
      for (double t : *p.head_temp_c) num(t);
    }
    out += "\n";
  }
  return out;
}

Status JoinPostures(calib::PostureSet from, size_t f, const std::string& name,
                    calib::PostureSet* into) {
  for (calib::Posture& p : from) {
    if (p.id < 0 || p.id >= kPostureIdStride) {
      return Error(name + ": posture " + std::to_string(p.id) +
                   ": with several posture sets ids must be within 0..999999 (they "
                   "become SET·1000000 + id)");
    }
    p.id += static_cast<int>(f + 1) * kPostureIdStride;
    into->push_back(std::move(p));
  }
  return Status::Ok();
}

}  // namespace tensorcal::formats
