// A stream server in a process of its own, for the test of running out of file
// descriptors: lowers RLIMIT_NOFILE to argv[1], serves on a free loopback port,
// prints "port N", and runs until its standard input closes.
#include <sys/resource.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>

#include "daemon/stream_server.h"

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: stream_fd_probe MAX_OPEN_FILES\n");
    return 2;
  }
  const rlim_t n = std::strtoul(argv[1], nullptr, 10);
  const rlimit limit{n, n};
  if (setrlimit(RLIMIT_NOFILE, &limit) != 0) {
    std::perror("setrlimit");
    return 1;
  }
  {
    tensorcal::daemon::StreamOptions o;
    o.listen = "127.0.0.1:0";
    o.max_clients = 1000;  // the fd limit comes first
    auto s = tensorcal::daemon::StreamServer::Start(o, nullptr);
    if (!s) {
      std::fprintf(stderr, "%s\n", s.error().c_str());
      return 1;
    }
    std::printf("port %d\n", (*s)->port());
    std::fflush(stdout);
    for (char c; read(0, &c, 1) > 0;) {
    }
  }  // the server and its sockets are gone before exit (and LeakSanitizer)
  return 0;
}
