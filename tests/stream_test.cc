// The daemon's stream server over real TCP on loopback.
#include <arpa/inet.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <nlohmann/json.hpp>
#include <thread>

#include "daemon/stream_server.h"

namespace tensorcal::daemon {
namespace {

using ::testing::HasSubstr;

// A stream client: connects, reads lines.
class Client {
 public:
  explicit Client(int port, int rcvbuf = 0) {
    fd_ = socket(AF_INET, SOCK_STREAM, 0);
    if (rcvbuf) setsockopt(fd_, SOL_SOCKET, SO_RCVBUF, &rcvbuf, sizeof rcvbuf);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(static_cast<uint16_t>(port));
    inet_pton(AF_INET, "127.0.0.1", &a.sin_addr);
    ok_ = connect(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0;
    timeval tv{2, 0};
    setsockopt(fd_, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  }
  ~Client() { close(fd_); }
  bool ok() const { return ok_; }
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
  void Send(const std::string& s) { (void)!send(fd_, s.data(), s.size(), MSG_NOSIGNAL); }

 private:
  int fd_ = -1;
  bool ok_ = false;
  std::string buf_;
};

std::unique_ptr<StreamServer> Server(size_t queue = 64) {
  StreamOptions o;
  o.listen = "127.0.0.1:0";
  o.client_queue = queue;
  auto s = StreamServer::Start(o, [] { return R"({"session":"idle","frames":42})"; });
  EXPECT_TRUE(s) << s.error();
  return std::move(*s);
}

void WaitForClients(const StreamServer& s, size_t n) {
  for (int k = 0; k < 200 && s.clients() < n; ++k)
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
}

TEST(Stream, SendsVersionThenEveryLineInOrderToEveryClient) {
  auto s = Server();
  Client a(s->port()), b(s->port());
  ASSERT_TRUE(a.ok() && b.ok());
  WaitForClients(*s, 2);
  EXPECT_THAT(a.Line(), HasSubstr(R"("class":"VERSION")"));
  EXPECT_THAT(b.Line(), HasSubstr(R"("class":"VERSION")"));
  for (int k = 0; k < 20; ++k)
    s->Publish(R"({"class":"TENSOR","seq":)" + std::to_string(k) + "}");
  for (int k = 0; k < 20; ++k) {
    EXPECT_EQ(nlohmann::json::parse(a.Line())["seq"], k);
    EXPECT_EQ(nlohmann::json::parse(b.Line())["seq"], k);
  }
}

TEST(Stream, AnswersStatusWithTheDaemonsAndTheClientsCounters) {
  auto s = Server();
  Client a(s->port());
  WaitForClients(*s, 1);
  a.Line();  // VERSION
  s->Publish(R"({"class":"TENSOR"})");
  a.Line();
  a.Send("{\"cmd\":\"status\"}\n");
  const nlohmann::json st = nlohmann::json::parse(a.Line());
  EXPECT_EQ(st["class"], "STATUS");
  EXPECT_EQ(st["session"], "idle");
  EXPECT_EQ(st["frames"], 42);
  EXPECT_EQ(st["client"]["dropped"], 0);
  EXPECT_GE(st["client"]["sent"], 2);
  a.Send("hello\n");
  EXPECT_THAT(a.Line(), HasSubstr(R"("class":"ERROR")"));
}

TEST(Stream, AStalledClientLosesLinesWithoutSlowingPublishOrTheOthers) {
  auto s = Server(256);
  Client stalled(s->port(), 4096);  // never reads
  Client fast(s->port());
  WaitForClients(*s, 2);
  // 40 MB in all: far beyond what the kernel buffers for the stalled client.
  const std::string pad(2000, 'x');
  const int lines = 20000;
  int got = 0, last = -1;  // TENSOR lines the reading client got, the last seq
  bool in_order = true;
  std::thread reader([&] {
    fast.Line();  // VERSION
    while (got < lines) {
      const std::string l = fast.Line();
      if (l.empty()) break;
      const nlohmann::json j = nlohmann::json::parse(l);
      if (j["class"] != "TENSOR") continue;
      in_order = in_order && j["seq"].get<int>() > last;
      last = j["seq"].get<int>();
      ++got;
    }
  });
  const auto t0 = std::chrono::steady_clock::now();
  double worst_publish_ms = 0;
  for (int k = 0; k < lines; ++k) {
    const auto p0 = std::chrono::steady_clock::now();
    s->Publish(R"({"class":"TENSOR","seq":)" + std::to_string(k) + R"(,"pad":")" + pad +
               "\"}");
    worst_publish_ms = std::max(
        worst_publish_ms,
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - p0)
            .count());
    if (k % 50 == 49)
      std::this_thread::sleep_for(std::chrono::milliseconds(1));  // ~50 000 lines/s
  }
  reader.join();
  const double took =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  // The reading client gets (nearly) everything, in order: on an idle machine all
  // of it; on a loaded CI machine its own thread may starve for a moment. The
  // stalled one loses most, and publishing never waits on it.
  EXPECT_GE(got, lines * 95 / 100);
  EXPECT_TRUE(in_order);
  EXPECT_GT(s->dropped() - static_cast<uint64_t>(lines - got),
            static_cast<uint64_t>(lines / 2));
  EXPECT_LT(worst_publish_ms, 200);
  EXPECT_LT(took, 10);
}

TEST(Stream, ALaggingClientIsToldHowManyLinesItLost) {
  auto s = Server(16);
  Client a(s->port(), 4096);
  WaitForClients(*s, 1);
  const std::string pad(2000, 'y');
  for (int k = 0; k < 4000; ++k)
    s->Publish(R"({"class":"TENSOR","pad":")" + pad + "\"}");  // 8 MB unread
  EXPECT_GT(s->dropped(), 1000u);
  int notices = 0, lost = 0;
  bool last = false;
  std::thread reader([&] {
    for (std::string l; !last && !(l = a.Line()).empty();) {
      if (l.find(R"("class":"DROPPED")") != std::string::npos) {
        ++notices;  // one per run of lost lines
        lost += nlohmann::json::parse(l)["lines"].get<int>();
      }
      last = l.find(R"("last":true)") != std::string::npos;
    }
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(500));  // it catches up
  s->Publish(R"({"class":"TENSOR","last":true})");
  reader.join();
  EXPECT_TRUE(last);
  EXPECT_GE(notices, 1);
  EXPECT_EQ(static_cast<uint64_t>(lost),
            s->dropped());  // every lost line is accounted for
}

TEST(Stream, OnlyTheConfiguredAddressIsBound) {
  StreamOptions o;
  o.listen = "localhost:4850";
  EXPECT_THAT(StreamServer::Start(o, nullptr).error(), HasSubstr("not an IPv4 address"));
  o.listen = "4850";
  EXPECT_THAT(StreamServer::Start(o, nullptr).error(),
              HasSubstr("listen must be ADDRESS:PORT"));
}

}  // namespace
}  // namespace tensorcal::daemon
