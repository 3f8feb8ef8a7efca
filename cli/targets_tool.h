// `tensorcal targets`: the buried targets of a day's NetCDF survey files
// (docs/targets.md), as GeoJSON or CSV.
#pragma once

#include <CLI/CLI.hpp>

namespace tensorcal::cli {

void AddTargetsTool(CLI::App& app);
// The exit code of `targets` when it ran, or -1.
int RunTargetsTool();

}  // namespace tensorcal::cli
