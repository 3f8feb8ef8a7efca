// A manual page (roff, man(7) macros) written from a CLI11 App: its
// description, every subcommand and every option with its description,
// default and whether it is required, so the page cannot drift from the parser.
// Both tensorcal(1) and tensorcald(8) are written this way.
//
//   ManualPage page{"tensorcal", 1, "User Commands", "…", {{"FILES", "…"}}};
//   WriteManual(app, page, std::cout);
#pragma once

#include <CLI/CLI.hpp>
#include <ostream>
#include <string>
#include <utility>
#include <vector>

namespace tensorcal::cli {

struct ManualPage {
  std::string name;     // "tensorcal"
  int section = 1;      // 1: user commands, 8: system administration
  std::string manual;   // "User Commands"
  std::string version;  // "tensorcal 0.1.0"
  // Sections after OPTIONS or COMMANDS: title and body (plain text; a blank line
  // starts a paragraph, a line starting with two spaces is shown as is).
  std::vector<std::pair<std::string, std::string>> extra;
};

// Escapes text for roff: backslashes, hyphens (so options copy and paste) and a
// leading dot or quote.
std::string RoffEscape(const std::string& text);
// Writes the .TH header and NAME.
void WriteManualHead(const ManualPage& page, const std::string& summary,
                     std::ostream& out);
// Writes plain-text sections (ManualPage::extra's format).
void WriteManualSections(const std::vector<std::pair<std::string, std::string>>& sections,
                         std::ostream& out);
// The whole page of app: head, SYNOPSIS, DESCRIPTION, OPTIONS, a COMMANDS
// section with each subcommand's options, then page.extra.
void WriteManual(const CLI::App& app, const ManualPage& page, std::ostream& out);

}  // namespace tensorcal::cli
