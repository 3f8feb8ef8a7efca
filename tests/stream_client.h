// The one client of tensorcald's TCP stream that every test uses (the stream
// server's, the parts', the daemon's): connects on loopback, reads whole lines,
// raw or parsed, and sends commands.
//
//   testing::StreamClient c(port);                 // 5 s receive timeout
//   nlohmann::json v = c.Next();                   // {"class":"VERSION",…}
//   c.Send("{\"cmd\":\"status\"}\n");
//   nlohmann::json st = c.Next("STATUS");          // skips other classes
#pragma once

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cmath>
#include <nlohmann/json.hpp>
#include <string>

namespace tensorcal::testing {

// A socket connected (or, nonblocking, connecting) to 127.0.0.1:port.
inline int ConnectLoopback(int port, bool nonblocking = false) {
  const int fd = socket(AF_INET, SOCK_STREAM | (nonblocking ? SOCK_NONBLOCK : 0), 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<uint16_t>(port));
  inet_pton(AF_INET, "127.0.0.1", &a.sin_addr);
  // A nonblocking connect is under way (EINPROGRESS); a failed one shows at
  // the first read or write, which is what the tests look at.
  if (connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0 && !nonblocking) {
    close(fd);
    return -1;
  }
  return fd;
}

class StreamClient {
 public:
  // `timeout_s`: how long a read waits for a line; `rcvbuf` (bytes), when not 0,
  // a small receive buffer, for a client that stalls the server sooner.
  explicit StreamClient(int port, double timeout_s = 5, int rcvbuf = 0) {
    fd_ = socket(AF_INET, SOCK_STREAM, 0);
    if (rcvbuf) setsockopt(fd_, SOL_SOCKET, SO_RCVBUF, &rcvbuf, sizeof rcvbuf);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(static_cast<uint16_t>(port));
    inet_pton(AF_INET, "127.0.0.1", &a.sin_addr);
    ok_ = connect(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0;
    const double whole = std::floor(timeout_s);
    timeval tv{static_cast<time_t>(whole),
               static_cast<suseconds_t>((timeout_s - whole) * 1e6)};
    setsockopt(fd_, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  }
  StreamClient(const StreamClient&) = delete;
  StreamClient& operator=(const StreamClient&) = delete;
  ~StreamClient() { close(fd_); }
  bool ok() const { return ok_; }
  // The next whole line without its newline; "" at the timeout or the end.
  std::string Line() {
    for (;;) {
      const size_t nl = buf_.find('\n');
      if (nl != std::string::npos) {
        std::string l = buf_.substr(0, nl);
        buf_.erase(0, nl + 1);
        return l;
      }
      char b[65536];
      const ssize_t n = recv(fd_, b, sizeof b, 0);
      if (n <= 0) return "";
      buf_.append(b, static_cast<size_t>(n));
    }
  }
  // The next line, parsed; null at the timeout or the end.
  nlohmann::json Next() {
    const std::string l = Line();
    return l.empty() ? nlohmann::json() : nlohmann::json::parse(l);
  }
  // The next line of a class (others skipped); null if none comes.
  nlohmann::json Next(const std::string& cls) {
    for (int k = 0; k < 10000; ++k) {
      nlohmann::json j = Next();
      if (j.is_null() || j["class"] == cls) return j;
    }
    return nlohmann::json();
  }
  // Best effort, as a client's write is: a closed server shows at the next read.
  void Send(const std::string& s) {
    if (send(fd_, s.data(), s.size(), MSG_NOSIGNAL) < 0) ok_ = false;
  }

 private:
  int fd_ = -1;
  bool ok_ = false;
  std::string buf_;
};

}  // namespace tensorcal::testing
