// A tensorcald started as its own process by a test (its stream's client is
// tests/stream_client.h): for the tests that go through the daemon as an
// operator would.
#pragma once

#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <regex>
#include <string>
#include <thread>

#include "formats/atomic_file.h"
#include "tests/stream_client.h"

namespace tensorcal::testing {

namespace fs = std::filesystem;

// A running tensorcald; its stderr goes to a file the test reads.
class Daemon {
 public:
  Daemon(const fs::path& config, const fs::path& log) : log_(log) {
    pid_ = fork();
    if (pid_ == 0) {
      const int fd = open(log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
      dup2(fd, 2);
      execl(TENSORCALD, TENSORCALD, "--config", config.c_str(),
            static_cast<char*>(nullptr));
      _exit(127);
    }
  }
  ~Daemon() {
    if (pid_ > 0 && !exited_) {
      kill(pid_, SIGKILL);
      waitpid(pid_, nullptr, 0);
    }
  }
  // The stream port, from the log ("stream on … (port N)"); 0 if it never started.
  int Port() {
    for (int k = 0; k < 500; ++k) {
      std::smatch m;
      const std::string log = Log();
      if (std::regex_search(log, m, std::regex(R"(\(port (\d+)\))")) &&
          log.find("ready:") != std::string::npos) {
        return std::stoi(m[1]);
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return 0;
  }
  std::string Log() const {
    return formats::ReadFile(log_.string()).ok() ? *formats::ReadFile(log_.string()) : "";
  }
  void Signal(int sig) { kill(pid_, sig); }
  pid_t pid() const { return pid_; }
  // Its resident memory now (VmRSS), in kB; 0 once it is gone.
  long RssKb() const {
    std::ifstream in("/proc/" + std::to_string(pid_) + "/status");
    for (std::string l; std::getline(in, l);)
      if (l.rfind("VmRSS:", 0) == 0) return std::stol(l.substr(6));
    return 0;
  }
  // Waits for the process to exit; returns its status, or -1 after `seconds`.
  int Wait(double seconds) {
    const auto end =
        std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
    while (std::chrono::steady_clock::now() < end) {
      int st = 0;
      if (waitpid(pid_, &st, WNOHANG) == pid_) {
        exited_ = true;
        return WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return -1;
  }

 private:
  fs::path log_;
  pid_t pid_ = -1;
  bool exited_ = false;
};

}  // namespace tensorcal::testing
