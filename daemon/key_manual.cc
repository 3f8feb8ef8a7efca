#include "daemon/key_manual.h"

#include <cmath>
#include <sstream>

#include "cli/cli_manual.h"
#include "daemon/config.h"

namespace tensorcal::daemon {
namespace {

using formats::KeySpec;
using formats::KeyType;
using formats::Reload;

std::string TypeName(const KeySpec& k) {
  switch (k.type) {
    case KeyType::kBool:
      return "boolean";
    case KeyType::kInt:
      return "integer";
    case KeyType::kNumber:
      return "number";
    case KeyType::kString:
      return "string";
    case KeyType::kIntList:
      return "list of integers";
    case KeyType::kNumberList:
      return "list of numbers";
    case KeyType::kStringList:
      return "list of strings";
  }
  return "value";
}

std::string ReloadText(Reload r) {
  switch (r) {
    case Reload::kLive:
      return "a reload (SIGHUP) applies it at once";
    case Reload::kReopen:
      return "a reload reopens its device with it";
    case Reload::kNextSession:
      return "a reload applies it from the next calibration session";
    case Reload::kRestart:
      return "only a restart applies it (a reload keeps the running value)";
  }
  return "";
}

std::string Bound(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

// "integer, 1 to 250000", "number, > 0", "string, one of: usb, sim, replay".
std::string Domain(const KeySpec& k) {
  std::string d = TypeName(k);
  if (k.count > 0)
    d += k.type == KeyType::kNumberList
             ? ", " + std::to_string(k.count) + " values or one for all"
             : ", " + std::to_string(k.count) + " values";
  const bool has_min = std::isfinite(k.range.min), has_max = std::isfinite(k.range.max);
  if (has_min && has_max && !k.range.min_open) {
    d += ", " + Bound(k.range.min) + " to " + Bound(k.range.max);
  } else {
    if (has_min)
      d +=
          std::string(k.range.min_open ? ", > " : ", \xe2\x89\xa5 ") + Bound(k.range.min);
    if (has_max) d += ", \xe2\x89\xa4 " + Bound(k.range.max);
  }
  if (!k.choices.empty()) {
    d += ", one of:";
    for (size_t i = 0; i < k.choices.size(); ++i) d += (i ? ", " : " ") + k.choices[i];
  }
  return d;
}

// The comment, unless it only repeats the choices Domain() lists.
std::string Comment(const KeySpec& k) {
  bool repeats = !k.choices.empty();
  for (const std::string& c : k.choices)
    repeats = repeats && k.comment.find(c) != std::string::npos;
  return repeats || k.comment.empty() ? "" : ": " + k.comment;
}

void WriteKeys(std::ostream& out) {
  std::string section = "-";
  for (const formats::Key<Config>& key : ConfigKeys().keys()) {
    const KeySpec& k = key.spec;
    if (formats::KeySection(k.name) != section) {
      section = formats::KeySection(k.name);
      out << ".SS \"[" << cli::RoffEscape(section) << "]\"\n";
    }
    out << ".TP\n\\fB" << cli::RoffEscape(k.name) << "\\fR = \\fI"
        << cli::RoffEscape(formats::FormatKeyValue(k.def)) << "\\fR\n"
        << cli::RoffEscape(Domain(k) + Comment(k) + ". Reload: " + ReloadText(k.reload) +
                           ".")
        << "\n";
  }
}

}  // namespace

void WriteConfigManual(std::ostream& out) {
  const cli::ManualPage page{
      "tensorcal.toml", 5, "File Formats", "tensorcal " TENSORCAL_VERSION, {}};
  cli::WriteManualHead(page, "the configuration of tensorcald, the tensorcal rig daemon",
                       out);
  cli::WriteManualSections(
      {{"SYNOPSIS", "/etc/tensorcal/tensorcal.toml"},
       {"DESCRIPTION",
        "One TOML file configures the daemon: its devices, the calibration sessions, the "
        "stream and the outputs. Each key below is written NAME = DEFAULT: the table "
        "(the part before the last dot) and the key within it. A key absent from the "
        "file "
        "takes its default. Unknown keys and tables are errors, so a typo never falls "
        "back "
        "to a default silently; tensorcald --check-config FILE lists every problem with "
        "its "
        "line and key.\n\nSIGHUP (systemctl reload tensorcald) rereads the file; each "
        "key "
        "says what a reload does with it. A reload with a problem keeps the running "
        "configuration.\n\nThe examples folder of the documentation holds a commented "
        "file "
        "with every key at its default (tensorcal.toml) and simulated rigs "
        "(sim-rig.toml) "
        "that need no hardware."}},
      out);
  out << ".SH KEYS\n";
  WriteKeys(out);
  cli::WriteManualSections(
      {{"FILES",
        "/etc/tensorcal/tensorcal.toml\n  the configuration (a conffile of the "
        "package)\n\n"
        "/usr/share/doc/tensorcal/examples/\n  example configurations"},
       {"SEE ALSO", "tensorcald(8), tensorcal(1)"}},
      out);
}

void WriteDaemonManual(const CLI::App& app, std::ostream& out) {
  cli::ManualPage page{
      "tensorcald", 8, "System Administration", "tensorcal " TENSORCAL_VERSION, {}};
  page.extra = {
      {"SIGNALS",
       "SIGHUP rereads the configuration (systemctl reload tensorcald); SIGTERM and "
       "SIGINT "
       "stop the daemon cleanly, closing the session's and the capture's files."},
      {"EXIT STATUS", "0 on a clean stop or a good --check-config, 1 on a problem."},
      {"FILES",
       "/etc/tensorcal/tensorcal.toml\n  the configuration, tensorcal.toml(5)\n\n"
       "/var/lib/tensorcal/\n  the state: sessions/, calibrations/ (active.json and the "
       "earlier ones), captures/\n\n"
       "/usr/lib/systemd/system/tensorcald.service\n  the unit; it runs the daemon as "
       "the tensorcal user\n\n"
       "/usr/share/doc/tensorcal/\n  the documentation and examples/"},
      {"LOGGING",
       "The daemon logs to stderr, which the journal keeps: journalctl -u tensorcald."},
      {"SEE ALSO", "tensorcal.toml(5), tensorcal(1), systemctl(1), journalctl(1)"}};
  cli::WriteManual(app, page, out);
}

}  // namespace tensorcal::daemon
