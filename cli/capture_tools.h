// Capture tools: `tensorcal record-sim` (a capture of the simulated rig) and
// `tensorcal replay` (the processing path over a capture); the stream's viewers,
// `tensorcal stream` and `tensorcal console` (cli/console_tool.h).
#pragma once

#include <CLI/CLI.hpp>

namespace tensorcal::cli {

void AddCaptureTools(CLI::App& app);
// The exit code of the capture tool that ran, or -1 when none was chosen.
int RunCaptureTools();

}  // namespace tensorcal::cli
