// Operator tools for the rig's devices: `tensorcal tmi`, `tensorcal sim-tmi`.
#pragma once

#include <CLI/CLI.hpp>

namespace tensorcal::cli {

// Adds the device subcommands to the app; RunDeviceTools runs whichever parsed
// and returns its exit code, or -1 when none of them was chosen.
void AddDeviceTools(CLI::App& app);
int RunDeviceTools();

}  // namespace tensorcal::cli
