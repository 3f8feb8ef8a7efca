// Survey tools: `tensorcal survey-map`, a map of the tensor invariant along the
// lines of a NetCDF survey file (docs/netcdf.md).
#pragma once

#include <CLI/CLI.hpp>

namespace tensorcal::cli {

void AddSurveyTools(CLI::App& app);
// The exit code of the subcommand that ran, or -1 if none of these did.
int RunSurveyTools();

}  // namespace tensorcal::cli
