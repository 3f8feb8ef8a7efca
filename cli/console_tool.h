// `tensorcal console`: the operator's web page for one rig's stream or every rig
// on an MQTT broker (console/console.h, docs/console.md).
#pragma once

#include <CLI/CLI.hpp>

namespace tensorcal::cli {

void AddConsoleTool(CLI::App& app);
// The exit code of `console` when it ran, or -1.
int RunConsoleTool();

}  // namespace tensorcal::cli
