// `tensorcal console` started as its own process by a test or a bench, and
// headless Chromium looking at its page as an operator's tablet would.
//
//   ConsoleProcess c({"--connect", "127.0.0.1:4850"}, dir / "console.log");
//   Chromium b(dir);
//   const Chromium::Page p = b.DumpDom(c.Url());  // p.dom, p.console (JS errors)
#pragma once

#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "tests/cli_runner.h"

namespace tensorcal::testing {

// A running `tensorcal console ARGS`; its stderr goes to `log`.
class ConsoleProcess {
 public:
  ConsoleProcess(const std::vector<std::string>& args, std::filesystem::path log)
      : log_(std::move(log)) {
    pid_ = fork();
    if (pid_ == 0) {
      const int fd = open(log_.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      dup2(fd, 2);
      std::vector<const char*> argv{TENSORCAL_CLI, "console"};
      for (const std::string& a : args) argv.push_back(a.c_str());
      argv.push_back(nullptr);
      execv(TENSORCAL_CLI, const_cast<char* const*>(argv.data()));
      _exit(127);
    }
  }
  ~ConsoleProcess() {
    if (pid_ > 0 && !exited_) {
      kill(pid_, SIGKILL);
      waitpid(pid_, nullptr, 0);
    }
  }
  ConsoleProcess(const ConsoleProcess&) = delete;
  ConsoleProcess& operator=(const ConsoleProcess&) = delete;
  std::string Log() const {
    std::ifstream in(log_);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
  }
  // The page's port, from the log ("console on http://HOST:PORT/"); 0 if the
  // console never came up within 10 s.
  int Port() {
    for (int k = 0; k < 1000; ++k) {
      std::smatch m;
      const std::string log = Log();
      if (std::regex_search(log, m, std::regex(R"(console on http://[^:/]+:(\d+)/)")))
        return std::stoi(m[1]);
      if (Wait(0) >= 0) return 0;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return 0;
  }
  std::string Url() { return "http://127.0.0.1:" + std::to_string(Port()) + "/"; }
  pid_t pid() const { return pid_; }
  void Signal(int sig) { kill(pid_, sig); }
  // Its exit status, waiting at most `seconds`; -1 while it runs.
  int Wait(double seconds) {
    const auto end =
        std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
    do {
      if (exited_) return status_;
      int st = 0;
      if (waitpid(pid_, &st, WNOHANG) == pid_) {
        exited_ = true;
        status_ = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
        return status_;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    } while (std::chrono::steady_clock::now() < end);
    return -1;
  }

 private:
  std::filesystem::path log_;
  pid_t pid_ = -1;
  bool exited_ = false;
  int status_ = -1;
};

// Headless Chromium, with a profile of its own under `dir`.
class Chromium {
 public:
  static constexpr const char* kPath = "/usr/bin/chromium";
  static bool Available() { return std::filesystem::exists(kPath); }
  explicit Chromium(std::filesystem::path dir) : dir_(std::move(dir)) {}
  struct Page {
    std::string dom;                   // --dump-dom: the DOM after the page's scripts ran
    std::vector<std::string> console;  // the page's console messages (errors among them)
    int code = -1;
  };
  Page DumpDom(const std::string& url) const { return Run("--dump-dom " + url); }
  Page Screenshot(const std::string& url, const std::filesystem::path& png, int width,
                  int height) const {
    return Run("--window-size=" + std::to_string(width) + "," + std::to_string(height) +
               " --screenshot=" + png.string() + " " + url);
  }

 private:
  Page Run(const std::string& args) const {
    const CommandResult r = RunCommand(
        std::string(kPath) +
        " --headless --no-sandbox --disable-gpu --disable-quic --no-first-run "
        "--disable-background-networking --disable-component-update --disable-sync "
        "--hide-scrollbars --force-device-scale-factor=1 --enable-logging=stderr --v=0 "
        "--user-data-dir=" +
        (dir_ / "chromium-profile").string() + " " + args);
    Page p;
    p.dom = r.out;
    p.code = r.code;
    std::istringstream in(r.err);
    for (std::string l; std::getline(in, l);)
      if (l.find(":CONSOLE") != std::string::npos) p.console.push_back(l);
    return p;
  }
  std::filesystem::path dir_;
};

// An attribute of the first element whose start tag matches `tag_regex`
// (e.g. R"(li data-device="adc")"), or "" when none does.
inline std::string Attribute(const std::string& dom, const std::string& tag_regex,
                             const std::string& attribute) {
  std::smatch m;
  if (!std::regex_search(dom, m, std::regex("<" + tag_regex + "[^>]*>"))) return "";
  const std::string tag = m[0];
  if (!std::regex_search(tag, m, std::regex(" " + attribute + "=\"([^\"]*)\"")))
    return "";
  return m[1];
}

}  // namespace tensorcal::testing
