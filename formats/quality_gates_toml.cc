// Quality gates files: [quality] through the gates' key table.
#include "formats/quality_gates_toml.h"

#include "formats/atomic_file.h"

namespace tensorcal::formats {

Result<calib::QualityGates> ParseGatesToml(const std::string& text,
                                           const std::string& name) {
  toml::table root;
  try {
    root = toml::parse(text, name);
  } catch (const toml::parse_error& e) {
    return Error(name + ":" + std::to_string(e.source().begin.line) + ": " +
                 std::string(e.description()));
  }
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
