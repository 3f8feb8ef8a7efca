#include "cli/cli_manual.h"

#include <sstream>

namespace tensorcal::cli {
namespace {

// "\fB\-c\fR, \fB\-\-config\fR \fITEXT\fR": the names an operator types.
std::string OptionTerm(const CLI::Option& opt) {
  std::string term;
  for (const std::string& s : opt.get_snames())
    term += (term.empty() ? "" : ", ") + std::string("\\fB\\-") + RoffEscape(s) + "\\fR";
  for (const std::string& l : opt.get_lnames())
    term +=
        (term.empty() ? "" : ", ") + std::string("\\fB\\-\\-") + RoffEscape(l) + "\\fR";
  if (opt.get_positional() && term.empty())
    term = "\\fI" + RoffEscape(opt.get_name()) + "\\fR";
  if (!opt.get_positional() && !opt.get_type_name().empty()) {  // a flag has none
    term += " \\fI" + RoffEscape(opt.get_type_name()) + "\\fR";
    if (opt.get_expected_max() > 1) term += " \\&...";
  }
  return term;
}

void WriteOption(const CLI::Option& opt, std::ostream& out) {
  out << ".TP\n" << OptionTerm(opt) << "\n";
  std::string text = opt.get_description();
  if (opt.get_required()) text += text.empty() ? "Required." : " (required).";
  if (!opt.get_default_str().empty())
    text += (text.empty() || text.back() == '.' ? " " : ". ") + std::string("Default: ") +
            opt.get_default_str() + ".";
  out << (text.empty() ? std::string("\\&") : RoffEscape(text)) << "\n";
}

// Every visible option of app (a hidden one has no group), help included.
void WriteOptions(const CLI::App& app, std::ostream& out) {
  for (const CLI::Option* opt : app.get_options())
    if (!opt->get_group().empty()) WriteOption(*opt, out);
}

void WriteCommand(const CLI::App& app, const std::string& path, std::ostream& out) {
  out << ".SS \"" << RoffEscape(path) << "\"\n"
      << RoffEscape(app.get_description()) << "\n";
  WriteOptions(app, out);
  for (const CLI::App* sub : app.get_subcommands([](const CLI::App*) { return true; }))
    if (!sub->get_group().empty()) WriteCommand(*sub, path + " " + sub->get_name(), out);
}

}  // namespace

std::string RoffEscape(const std::string& text) {
  std::string out;
  bool line_start = true;
  for (const char c : text) {
    if (line_start && (c == '.' || c == '\'')) out += "\\&";
    if (c == '\\') {
      out += "\\e";
    } else if (c == '-') {
      out += "\\-";
    } else {
      out += c;
    }
    line_start = c == '\n';
  }
  return out;
}

void WriteManualHead(const ManualPage& page, const std::string& summary,
                     std::ostream& out) {
  std::string upper = page.name;
  for (char& c : upper)
    c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  out << ".\\\" Generated from the program's own tables; do not edit.\n"
      << ".TH \"" << RoffEscape(upper) << "\" " << page.section << " \"\" \""
      << RoffEscape(page.version) << "\" \"" << page.manual << "\"\n"
      << ".SH NAME\n"
      << RoffEscape(page.name) << " \\- " << RoffEscape(summary) << "\n";
}

void WriteManualSections(const std::vector<std::pair<std::string, std::string>>& sections,
                         std::ostream& out) {
  for (const auto& [title, body] : sections) {
    out << ".SH \"" << RoffEscape(title) << "\"\n";
    std::istringstream lines(body);
    bool verbatim = false;
    for (std::string line; std::getline(lines, line);) {
      const bool pre = line.rfind("  ", 0) == 0;
      if (pre != verbatim) out << (pre ? ".PP\n.nf\n.RS 4\n" : ".RE\n.fi\n");
      verbatim = pre;
      if (line.empty()) {
        out << ".PP\n";
      } else {
        out << RoffEscape(pre ? line.substr(2) : line) << "\n";
      }
    }
    if (verbatim) out << ".RE\n.fi\n";
  }
}

void WriteManual(const CLI::App& app, const ManualPage& page, std::ostream& out) {
  std::string summary = app.get_description();
  if (const size_t colon = summary.find(": "); colon != std::string::npos)
    summary = summary.substr(colon + 2);
  WriteManualHead(page, summary, out);
  const auto subs =
      app.get_subcommands([](const CLI::App* s) { return !s->get_group().empty(); });
  out << ".SH SYNOPSIS\n.B " << RoffEscape(page.name) << "\n"
      << (subs.empty() ? "[\\fIOPTIONS\\fR]" : "\\fICOMMAND\\fR [\\fIOPTIONS\\fR]")
      << "\n"
      << ".SH DESCRIPTION\n"
      << RoffEscape(app.get_description()) << "\n"
      << ".SH OPTIONS\n";
  WriteOptions(app, out);
  if (!subs.empty()) out << ".SH COMMANDS\n";
  for (const CLI::App* sub : subs)
    WriteCommand(*sub, page.name + " " + sub->get_name(), out);
  WriteManualSections(page.extra, out);
}

}  // namespace tensorcal::cli
