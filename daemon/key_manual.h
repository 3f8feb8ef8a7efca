// tensorcal.toml(5) and tensorcald(8), written from the daemon's own tables:
// every key of ConfigKeys() with its type, range, default and what a reload
// does with it, and tensorcald's options from its CLI11 App. Run at build time
// (tensorcald --man 5, --man 8) so the installed pages cannot drift.
#pragma once

#include <CLI/CLI.hpp>
#include <ostream>

namespace tensorcal::daemon {

// tensorcal.toml(5).
void WriteConfigManual(std::ostream& out);
// tensorcald(8), from the daemon's command line.
void WriteDaemonManual(const CLI::App& app, std::ostream& out);

}  // namespace tensorcal::daemon
