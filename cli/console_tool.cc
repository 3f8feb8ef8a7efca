// `tensorcal console`: options, start, and a clean stop on SIGINT or SIGTERM.
#include "cli/console_tool.h"

#include <signal.h>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include <iostream>

#include "console/console.h"

namespace tensorcal::cli {
namespace {

CLI::App* g_cmd = nullptr;
console::ConsoleOptions g_o;

}  // namespace

void AddConsoleTool(CLI::App& app) {
  g_cmd = app.add_subcommand(
      "console", "the operator's web page: one rig's stream, or every rig on a broker");
  g_cmd->add_option("--connect", g_o.connect, "ADDRESS:PORT of the rig's stream");
  g_cmd->add_option("--mqtt", g_o.mqtt,
                    "HOST:PORT, mqtt://HOST:PORT or mqtts://HOST:PORT: every rig on it");
  g_cmd
      ->add_option("--listen", g_o.listen,
                   "ADDRESS:PORT of the page; off loopback needs --token-file")
      ->capture_default_str();
  g_cmd->add_option("--token-file", g_o.token_file,
                    "the page's token (one line, mode 0600): every request must carry it "
                    "(Authorization: Bearer, or the login form's cookie)");
  g_cmd->add_option("--control-token-file", g_o.control_token_file,
                    "the daemon's [stream] control_token_file: enables \"start the "
                    "configured session now\"");
  g_cmd->add_option("--disk", g_o.disk,
                    "a folder (the rig's state folder) whose disk use the board shows");
  g_cmd->add_option("--sessions-dir", g_o.sessions_dir,
                    "STATE_DIR/sessions: link each session's report");
  g_cmd->add_option("--ca-file", g_o.ca_file, "--mqtt over TLS: the broker's CA (PEM)");
  g_cmd->add_option("--credentials-file", g_o.credentials_file,
                    "--mqtt: a file with user:password (mode 0600)");
}

int RunConsoleTool() {
  if (!g_cmd || !*g_cmd) return -1;
  // Block the stop signals in every thread; this one waits for them.
  sigset_t stop;
  sigemptyset(&stop);
  sigaddset(&stop, SIGINT);
  sigaddset(&stop, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &stop, nullptr);
  // stderr, as tensorcald logs: journald or the terminal, and stdout stays free.
  spdlog::set_default_logger(spdlog::stderr_color_mt("console"));
  spdlog::set_pattern("%Y-%m-%dT%H:%M:%S.%e %l %v");
  auto c = console::Console::Start(g_o);
  if (!c) {
    std::cerr << "tensorcal console: " << c.error() << "\n";
    return 1;
  }
  int sig = 0;
  sigwait(&stop, &sig);
  spdlog::info("console: {}, stopping", sig == SIGINT ? "SIGINT" : "SIGTERM");
  (*c)->Stop();
  c->reset();
  return 0;
}

}  // namespace tensorcal::cli
