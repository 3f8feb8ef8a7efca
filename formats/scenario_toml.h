// Simulation scenarios from TOML (see config/sim-*.toml for every key).
// Unknown keys and wrong types are errors naming the file, line and key.
#pragma once

#include <cstdint>
#include <optional>
#include <string>

#include "common/result.h"
#include "sim/scenario.h"

namespace tensorcal::formats {

struct ScenarioFile {
  sim::Scenario scenario;
  std::optional<uint64_t> seed;  // the file's `seed`, when given
};

Result<ScenarioFile> ParseScenarioToml(const std::string& text, const std::string& name);
Result<ScenarioFile> ReadScenarioToml(const std::string& path);

}  // namespace tensorcal::formats
