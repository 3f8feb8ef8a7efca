// `tensorcal record-sim --config rig.toml`: a capture of the simulated survey
// that a tensorcald configuration describes ([adc] rate and scenario, [gnss]
// sim survey, [geometry] and [[sim.target]]), made faster than real time and the
// same for the same seed.
#pragma once

#include <cstdint>
#include <optional>
#include <string>

#include "common/result.h"
#include "daemon/config.h"

namespace tensorcal::cli {

struct RecordSurveyArgs {
  std::string config, out;
  double seconds = 60;
  uint64_t seed = 7;
  std::optional<unsigned> rate;         // overrides [adc] rate_hz
  std::optional<std::string> scenario;  // overrides [adc] sim_scenario
};

// The exit code: 0, or 1 with the reason on stderr.
int RecordSurvey(const RecordSurveyArgs& a);

// A tensorcald config read and checked as text, as the daemon would (without
// what only the rig's host can check): the first problem names file and line.
Result<daemon::Config> ReadRigConfig(const std::string& path);

}  // namespace tensorcal::cli
