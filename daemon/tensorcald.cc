// tensorcald: the rig daemon's main.
#include <glog/logging.h>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include <CLI/CLI.hpp>
#include <csignal>
#include <cstdio>
#include <iostream>

#include "daemon/config.h"
#include "daemon/daemon.h"
#include "daemon/key_manual.h"

int main(int argc, char** argv) {
  FLAGS_minloglevel = google::GLOG_FATAL;
  google::InitGoogleLogging(argv[0]);
  CLI::App app{"tensorcald: the rig daemon of tensorcal"};
  std::string config = "/etc/tensorcal/tensorcal.toml", check;
  app.add_option("--config", config, "configuration file")->capture_default_str();
  app.add_option("--check-config", check,
                 "validate this file, report every problem, and exit");
  app.set_version_flag("--version", "tensorcald " TENSORCAL_VERSION);
  int man = 0;  // hidden: the build writes the manual pages with it
  app.add_option("--man", man, "")->check(CLI::IsMember({5, 8}))->group("");
  CLI11_PARSE(app, argc, argv);
  if (man == 5) tensorcal::daemon::WriteConfigManual(std::cout);
  if (man == 8) tensorcal::daemon::WriteDaemonManual(app, std::cout);
  if (man != 0) return 0;
  // stderr: journald picks it up.
  spdlog::set_default_logger(spdlog::stderr_color_mt("tensorcald"));
  spdlog::set_pattern("%Y-%m-%dT%H:%M:%S.%e %^%l%$ %v");
  if (!check.empty()) {
    const tensorcal::daemon::ConfigCheck c = tensorcal::daemon::CheckConfig(check);
    for (const std::string& p : c.problems) std::cerr << p << "\n";
    std::cout << check << ": "
              << (c.ok() ? "ok" : std::to_string(c.problems.size()) + " problem(s)")
              << "\n";
    return c.ok() ? 0 : 1;
  }
  std::signal(SIGTERM, [](int) { tensorcal::daemon::Daemon::RequestStop(); });
  std::signal(SIGINT, [](int) { tensorcal::daemon::Daemon::RequestStop(); });
  std::signal(SIGHUP, [](int) { tensorcal::daemon::Daemon::RequestReload(); });
  std::signal(SIGPIPE, SIG_IGN);
  return tensorcal::daemon::Daemon(config).Run();
}
