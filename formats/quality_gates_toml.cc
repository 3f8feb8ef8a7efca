// Quality gates files: [quality] through the gates' key table.
#include "formats/quality_gates_toml.h"

#include "formats/atomic_file.h"

namespace tensorcal::formats {

Result<calib::QualityGates> ParseGatesToml(const std::string& text,
                                           const std::string& name) {
  Result<toml::table> parsed = ParseToml(text, name);
  if (!parsed) return Error(parsed.error());
  const toml::table& root = *parsed;
  if (!root["quality"].as_table()) return Error(name + ": no [quality] table");
  static const KeyTable<calib::QualityGates> table(GateKeys<calib::QualityGates>(
      "quality.", [](auto& g) -> auto& { return g; }));
  calib::QualityGates g;
  KeyReport report(name);
  table.Read(root, &g, &report);
  std::string why;
  if (report.problems().empty() && !g.IsValid(&why)) report.Problem("quality", why);
  if (!report.problems().empty()) return Error(report.problems().front());
  return g;
}

Result<calib::QualityGates> ReadGatesToml(const std::string& path) {
  Result<std::string> text = ReadFile(path);
  if (!text) return Error(text.error());
  return ParseGatesToml(*text, path);
}

}  // namespace tensorcal::formats
