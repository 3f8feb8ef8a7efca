// Runs a command (usually the `tensorcal` binary) as an operator would, for the
// tests that go through the CLI: exit code, stdout and stderr.
#pragma once

#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace tensorcal::testing {

struct CommandResult {
  int code = -1;    // exit status; -1 when killed by a signal
  std::string out;  // stdout
  std::string err;  // stderr
  std::string all() const { return out + err; }
};

// Runs `command` with sh in `dir` (empty: the current directory).
inline CommandResult RunCommand(const std::string& command,
                                const std::filesystem::path& dir = {}) {
  char tmpl[] = "/tmp/tensorcal-stderr-XXXXXX";
  const int fd = mkstemp(tmpl);
  if (fd >= 0) close(fd);
  const std::string cd = dir.empty() ? "" : "cd '" + dir.string() + "' && ";
  CommandResult r;
  FILE* p = popen((cd + command + " 2>'" + tmpl + "'").c_str(), "r");
  if (p) {
    char buf[65536];
    size_t n;
    while ((n = fread(buf, 1, sizeof buf, p)) > 0) r.out.append(buf, n);
    const int st = pclose(p);
    r.code = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  }
  std::ifstream e(tmpl);
  std::stringstream ss;
  ss << e.rdbuf();
  r.err = ss.str();
  std::remove(tmpl);
  return r;
}

// The tensorcal binary under test with these arguments.
inline CommandResult Tensorcal(const std::string& args,
                               const std::filesystem::path& dir = {}) {
  return RunCommand("'" TENSORCAL_CLI "' " + args, dir);
}

}  // namespace tensorcal::testing
