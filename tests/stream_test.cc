// The daemon's stream server over real TCP on loopback.
#include <arpa/inet.h>
#include <fcntl.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <malloc.h>
#include <netinet/in.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <functional>
#include <mutex>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>

#if defined(__SANITIZE_ADDRESS__)
// GCC's sanitizer headers lack allocator_interface.h (clang's has it), but its
// ASan runtime defines the function: declared here for both compilers.
extern "C" size_t __sanitizer_get_current_allocated_bytes();
#define TENSORCAL_ASAN 1
#endif

#include "daemon/stream_server.h"
#include "tests/stream_client.h"

namespace tensorcal::daemon {
namespace {

using testing::ConnectLoopback;
using ::testing::HasSubstr;
using testing::StreamClient;

// How long a client waits for a line here.
constexpr double kWait = 2;

std::unique_ptr<StreamServer> Server(size_t queue = 64) {
  StreamOptions o;
  o.listen = "127.0.0.1:0";
  o.client_queue = queue;
  auto s = StreamServer::Start(o, [] {
    return rig::StatusReport{.session = "idle", .counters = {{"frames", 42}}};
  });
  EXPECT_TRUE(s) << s.error();
  return std::move(*s);
}

void WaitForClients(const StreamServer& s, size_t n) {
  for (int k = 0; k < 400 && s.clients() < n; ++k)
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
}

// The resident set now, and its peak since the last ResetPeakResident().
size_t Resident(const char* which) {
  std::ifstream f("/proc/self/status");
  for (std::string l; std::getline(f, l);)
    if (l.rfind(which, 0) == 0) return std::stoull(l.substr(std::strlen(which))) * 1024;
  return 0;
}
size_t ResetPeakResident() {
  malloc_trim(0);  // so that reusing freed memory shows too
  std::ofstream("/proc/self/clear_refs") << "5";  // VmHWM := VmRSS
  return Resident("VmRSS:");
}

// What the process holds, in bytes: its resident set; under ASan, whose
// quarantine keeps freed memory resident on purpose, the bytes allocated.
size_t MemoryInUse() {
#ifdef TENSORCAL_ASAN
  return __sanitizer_get_current_allocated_bytes();
#else
  return Resident("VmRSS:");
#endif
}

// A hostile client: sends `total` bytes of `line` over and over, reading and
// discarding the replies only if `drain`. It stops when all is sent or when the
// server has taken nothing for 1 s (as it must once the client's queue is full).
// Returns the bytes the server took.
size_t Flood(int port, const std::string& line, size_t total, bool drain) {
  const int fd = ConnectLoopback(port, true);
  std::string chunk;
  while (chunk.size() < 65536) chunk += line;
  size_t sent = 0, at = 0;
  auto progress = std::chrono::steady_clock::now();
  while (sent < total &&
         std::chrono::steady_clock::now() - progress < std::chrono::seconds(1)) {
    pollfd p{fd, static_cast<short>(POLLOUT | (drain ? POLLIN : 0)), 0};
    poll(&p, 1, 100);
    if (p.revents & POLLIN) {
      char sink[65536];
      (void)!recv(fd, sink, sizeof sink, MSG_DONTWAIT);
    }
    if (!(p.revents & POLLOUT)) continue;
    const ssize_t n = send(fd, chunk.data() + at, chunk.size() - at, MSG_NOSIGNAL);
    if (n <= 0) break;
    sent += static_cast<size_t>(n);
    at = (at + static_cast<size_t>(n)) % chunk.size();
    progress = std::chrono::steady_clock::now();
  }
  close(fd);
  return sent;
}

// What a good client saw while a hostile one ran.
struct UnderFlood {
  double worst_gap_s = 0;      // longest wait between two lines it got
  double worst_publish_s = 0;  // longest Publish() call
  double grew_mb = 0;          // peak of MemoryInUse() above its start
  int got = 0;                 // TENSOR lines it got
  int published = 0;
};

// Publishes a TENSOR line at 20 Hz while `flood` runs (and 1 s after), read by
// a good client.
UnderFlood PublishWhile(StreamServer& s, const std::function<void()>& flood) {
  using Clock = std::chrono::steady_clock;
  UnderFlood u;
  StreamClient good(s.port(), kWait);
  good.Line();  // VERSION
  const size_t base = MemoryInUse();
  std::atomic<bool> flooding{true};
  std::thread hostile([&] {
    flood();
    flooding = false;
  });
  std::thread reader([&] {
    auto last = Clock::now();
    for (;;) {
      const std::string l = good.Line();
      const auto now = Clock::now();
      u.worst_gap_s =
          std::max(u.worst_gap_s, std::chrono::duration<double>(now - last).count());
      last = now;
      if (l.empty() || l.find(R"("last":true)") != std::string::npos) break;
      u.got += l.find(R"("class":"TENSOR")") != std::string::npos;
    }
  });
  size_t peak = base;
  auto quiet_since = Clock::now();
  for (int k = 0; flooding || Clock::now() - quiet_since < std::chrono::seconds(1); ++k) {
    if (flooding) quiet_since = Clock::now();
    const auto p0 = Clock::now();
    s.Publish(R"({"class":"TENSOR","seq":)" + std::to_string(k) + "}");
    u.worst_publish_s = std::max(
        u.worst_publish_s, std::chrono::duration<double>(Clock::now() - p0).count());
    ++u.published;
    peak = std::max(peak, MemoryInUse());
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  s.Publish(R"({"class":"TENSOR","last":true})");
  hostile.join();
  reader.join();
  u.grew_mb = (static_cast<double>(peak) - static_cast<double>(base)) / 1e6;
  std::printf(
      "memory +%.1f MB, worst wait %.3f s, worst Publish %.4f s, %d of %d lines\n",
      u.grew_mb, u.worst_gap_s, u.worst_publish_s, u.got, u.published);
  return u;
}

TEST(Stream, SendsVersionThenEveryLineInOrderToEveryClient) {
  auto s = Server();
  StreamClient a(s->port(), kWait), b(s->port(), kWait);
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
  StreamClient a(s->port(), kWait);
  WaitForClients(*s, 1);
  a.Line();  // VERSION
  s->Publish(R"({"class":"TENSOR"})");
  a.Line();
  a.Send("{\"cmd\":\"status\"}\n");
  const nlohmann::json st = nlohmann::json::parse(a.Line());
  EXPECT_EQ(st["class"], "STATUS");
  EXPECT_EQ(st["session"], "idle");
  EXPECT_EQ(st["counters"]["frames"], 42);
  EXPECT_EQ(st["client"]["dropped"], 0);
  EXPECT_GE(st["client"]["sent"], 2);
  a.Send("hello\n");
  EXPECT_THAT(a.Line(), HasSubstr(R"("class":"ERROR")"));
}

// The lines the server writes itself, byte for byte as clients have always
// seen them (now made by rig/lines.h): a STATUS and both ERRORs (DROPPED:
// ALaggingClientIsToldHowManyLinesItLost; too many clients:
// ThreeHundredClientsAtOnceAreEachServedOrRefusedWithAReason).
TEST(Stream, TheServersOwnLinesKeepTheirBytes) {
  auto s = Server(16);
  StreamClient a(s->port());
  WaitForClients(*s, 1);
  EXPECT_EQ(a.Line(), R"({"class":"VERSION","release":"tensorcal","proto":1})");
  a.Send("{\"cmd\":\"status\"}\n");
  EXPECT_THAT(
      a.Line(),
      ::testing::MatchesRegex(
          R"(\{"class":"STATUS","calibration":"","counters":\{"frames":42\},)"
          R"("devices":\{\},"outputs":\{\},"session":"idle",)"
          R"("client":\{"sent":[0-9]+,"dropped":0,"queued":[0-9]+\},"clients":1\})"));
  a.Send("hello\n");
  EXPECT_EQ(
      a.Line(),
      R"({"class":"ERROR","message":"unknown command; send {\"cmd\":\"status\"}"})");
  a.Send(std::string(10000, 'x'));
  EXPECT_EQ(
      a.Line(),
      R"({"class":"ERROR","message":"line longer than 4096 bytes: not a command"})");
}

TEST(Stream, AStalledClientLosesLinesWithoutSlowingPublishOrTheOthers) {
  // The publisher stays at most kAhead lines ahead of what the reading client
  // has received, so that client must get every line however long its thread
  // starves (a loaded machine, ASan): its queue of 2048 never fills. The stalled
  // client never reads, and nothing may wait for it: not Publish(), not the
  // reading client (which gives up after 10 s without a line).
  constexpr int kAhead = 512;
  auto s = Server(2048);
  StreamClient stalled(s->port(), kWait, 4096);  // never reads
  StreamClient fast(s->port(), 10);
  WaitForClients(*s, 2);
  // 40 MB in all: far beyond what the kernel buffers for the stalled client.
  const std::string pad(2000, 'x');
  const int lines = 20000;
  std::mutex mu;
  std::condition_variable progressed;
  int got = 0, last = -1;  // TENSOR lines the reading client got, the last seq
  bool in_order = true, reader_done = false;
  std::thread reader([&] {
    fast.Line();  // VERSION
    for (bool more = true; more;) {
      const std::string l = fast.Line();
      if (l.empty()) break;
      const size_t at = l.find(R"("seq":)");  // cheaper than parsing 2 kB of JSON
      if (l.find(R"("class":"TENSOR")") == std::string::npos || at == std::string::npos)
        continue;
      const int seq = std::atoi(l.c_str() + at + 6);
      {
        std::lock_guard lock(mu);
        in_order = in_order && seq > last;
        last = seq;
        more = ++got < lines;
      }
      progressed.notify_one();
    }
    std::lock_guard lock(mu);
    reader_done = true;
    progressed.notify_one();
  });
  const auto t0 = std::chrono::steady_clock::now();
  double worst_publish_ms = 0;
  for (int k = 0; k < lines; ++k) {
    {
      std::unique_lock lock(mu);
      progressed.wait(lock, [&] { return reader_done || got >= k - kAhead; });
      if (reader_done) break;  // it timed out: the failure shows below
    }
    const auto p0 = std::chrono::steady_clock::now();
    s->Publish(R"({"class":"TENSOR","seq":)" + std::to_string(k) + R"(,"pad":")" + pad +
               "\"}");
    worst_publish_ms = std::max(
        worst_publish_ms,
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - p0)
            .count());
  }
  reader.join();
  const double took =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  // The reading client gets everything, in order; the stalled one loses most
  // (every drop is its), and publishing never waits on it.
  EXPECT_EQ(got, lines);
  EXPECT_TRUE(in_order);
  EXPECT_GT(s->dropped(), static_cast<uint64_t>(lines / 2));
  EXPECT_LT(worst_publish_ms, 200);
  EXPECT_LT(took, 30);
}

TEST(Stream, ALaggingClientIsToldHowManyLinesItLost) {
  auto s = Server(16);
  StreamClient a(s->port(), kWait, 4096);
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
        EXPECT_THAT(l,
                    ::testing::MatchesRegex(R"(\{"class":"DROPPED","lines":[0-9]+\})"));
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

// A client flooding the server with commands or
// garbage costs the daemon only its own queue, and never delays the others.
TEST(Stream, ACommandFloodFromAClientThatNeverReadsCostsOnlyItsOwnQueue) {
  StreamOptions o;
  o.listen = "127.0.0.1:0";
  const rig::StatusReport status{.session = std::string(500, 's')};
  auto s = StreamServer::Start(o, [&] { return status; });
  ASSERT_TRUE(s) << s.error();
  size_t took = 0;
  const std::string cmd = "{\"cmd\":\"status\"}\n";
  const UnderFlood u = PublishWhile(
      **s, [&] { took = Flood((*s)->port(), cmd, 200000 * cmd.size(), false); });
  EXPECT_LT(u.grew_mb, 50) << "the server took " << took << " bytes of commands";
  EXPECT_LT(u.worst_gap_s, 0.5);
  EXPECT_LT(u.worst_publish_s, 0.1);
  EXPECT_GE(u.got, u.published - 1);  // the good client lost nothing
}

TEST(Stream, AGarbageFloodFromAClientThatNeverReadsCostsOnlyItsOwnQueue) {
  auto s = Server(1024);
  size_t took = 0;
  const UnderFlood u =
      PublishWhile(*s, [&] { took = Flood(s->port(), "garbage\n", 50'000'000, false); });
  EXPECT_LT(u.grew_mb, 50) << "the server took " << took << " bytes of garbage";
  EXPECT_LT(u.worst_gap_s, 0.5);
  EXPECT_LT(u.worst_publish_s, 0.1);
  EXPECT_GE(u.got, u.published - 1);
}

// The same flood from a client that reads its replies: all 50 MB go through the
// server, and the good client still gets every line on time.
TEST(Stream, AGarbageFloodFromAClientThatReadsRepliesIsServedWithoutStarvingOthers) {
  auto s = Server(1024);
  size_t took = 0;
  const std::string junk = "not a command, just some garbage text 0123456789\n";
  const UnderFlood u =
      PublishWhile(*s, [&] { took = Flood(s->port(), junk, 50'000'000, true); });
  EXPECT_GE(took, 50'000'000u);
  EXPECT_LT(u.grew_mb, 50);
  EXPECT_LT(u.worst_gap_s, 0.5);
  EXPECT_LT(u.worst_publish_s, 0.1);
  EXPECT_GE(u.got, u.published - 1);
}

// A client list that grows moves pointers; it never copies a
// client's queue (50 MB here). Lines of 200 kB are mapped fresh under ASan too,
// so a copy shows in the peak resident set whatever the allocator.
TEST(Stream, ANewClientDoesNotCopyAnotherClientsFullQueue) {
  auto s = Server(256);
  StreamClient stalled(s->port(), kWait, 4096);  // never reads
  WaitForClients(*s, 1);
  const std::string pad(200000, 'z');
  for (int k = 0; k < 300; ++k) s->Publish(R"({"class":"TENSOR","pad":")" + pad + "\"}");
  std::this_thread::sleep_for(std::chrono::milliseconds(200));  // its socket is full
  const size_t base = ResetPeakResident();
  std::vector<std::unique_ptr<StreamClient>> more;
  for (size_t k = 0; k < 40; ++k) {  // the list grows past 2, 4, 8, 16 and 32
    more.push_back(std::make_unique<StreamClient>(s->port(), kWait));
    WaitForClients(*s, k + 2);
  }
  ASSERT_EQ(s->clients(), 41u);
  const double grew_mb =
      (static_cast<double>(Resident("VmHWM:")) - static_cast<double>(base)) / 1e6;
  std::printf("peak resident +%.1f MB over 40 new clients\n", grew_mb);
  EXPECT_LT(grew_mb, 20);  // a copy of the queue would be 50
}

// The kernel's accept queue of the listening socket, as `ss` shows it (-1
// without ss).
int ListenBacklog(int port) {
  const std::string cmd = "ss -Hltn 'sport = :" + std::to_string(port) + "' 2>/dev/null";
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return -1;
  char state[32];
  int queued = 0, backlog = -1;
  if (std::fscanf(p, "%31s %d %d", state, &queued, &backlog) != 3) backlog = -1;
  pclose(p);
  return backlog;
}

// 300 clients at once, a cap of 64: each is served or told why
// not within a few seconds.
TEST(Stream, ThreeHundredClientsAtOnceAreEachServedOrRefusedWithAReason) {
  StreamOptions o;
  o.listen = "127.0.0.1:0";
  o.max_clients = 64;
  auto s = StreamServer::Start(o, nullptr);
  ASSERT_TRUE(s) << s.error();
  const int backlog = ListenBacklog((*s)->port());
  if (backlog >= 0) {
    EXPECT_GE(backlog, 128);
  }
  using Clock = std::chrono::steady_clock;
  const auto t0 = Clock::now();
  std::vector<int> fds;
  for (int k = 0; k < 300; ++k) fds.push_back(ConnectLoopback((*s)->port(), true));
  std::vector<std::string> first(fds.size());
  std::vector<bool> answered(fds.size(), false);
  size_t n_answered = 0;
  while (n_answered < fds.size() && Clock::now() - t0 < std::chrono::seconds(10)) {
    std::vector<pollfd> p;
    for (const int fd : fds) p.push_back({fd, POLLIN, 0});
    poll(p.data(), p.size(), 100);
    for (size_t k = 0; k < fds.size(); ++k) {
      if (answered[k] || !(p[k].revents & (POLLIN | POLLHUP))) continue;
      char b[512];
      const ssize_t n = recv(fds[k], b, sizeof b, MSG_DONTWAIT);
      if (n > 0) first[k].append(b, static_cast<size_t>(n));
      if (n == 0 || first[k].find('\n') != std::string::npos) {
        answered[k] = true;
        ++n_answered;
      }
    }
  }
  const double took = std::chrono::duration<double>(Clock::now() - t0).count();
  int served = 0, refused = 0;
  for (const std::string& l : first) {
    served += l.find(R"("class":"VERSION")") != std::string::npos;
    refused += l == "{\"class\":\"ERROR\",\"message\":\"too many clients (64)\"}\n";
  }
  EXPECT_EQ(n_answered, fds.size());
  EXPECT_LT(took, 5);
  EXPECT_EQ(served, 64);
  EXPECT_EQ(refused, 236);
  EXPECT_EQ((*s)->clients(), 64u);
  EXPECT_EQ((*s)->refused(), 236u);
  for (const int fd : fds) close(fd);
}

// utime + stime of a process, in seconds.
double CpuSeconds(pid_t pid) {
  std::ifstream f("/proc/" + std::to_string(pid) + "/stat");
  std::string stat((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  std::istringstream rest(stat.substr(stat.rfind(')') + 2));
  std::string field;
  double ticks = 0;
  for (int k = 3; k <= 15 && rest >> field; ++k) {
    if (k >= 14) ticks += std::stod(field);  // fields 14 and 15
  }
  return ticks / static_cast<double>(sysconf(_SC_CLK_TCK));
}

// Waits up to `seconds` for a line on fd (a socket or a pipe); "" if none.
std::string LineWithin(int fd, double seconds) {
  std::string got;
  const auto end =
      std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  while (got.find('\n') == std::string::npos && std::chrono::steady_clock::now() < end) {
    pollfd p{fd, POLLIN, 0};
    if (poll(&p, 1, 50) <= 0) continue;
    char b[1];  // one byte at a time: what follows the line stays unread
    const ssize_t n = read(fd, b, sizeof b);  // a socket or a pipe
    if (n == 0) break;
    if (n > 0) got.append(b, static_cast<size_t>(n));
  }
  return got.substr(0, got.find('\n'));
}

// Out of file descriptors, the server logs it once, backs off
// instead of spinning, and serves again once descriptors are free. The server
// runs in a child process (tests/stream_fd_probe.cc) with RLIMIT_NOFILE at 24.
TEST(Stream, OutOfFileDescriptorsItLogsOnceBacksOffAndRecovers) {
  int out[2], in[2];
  ASSERT_EQ(pipe2(out, O_CLOEXEC), 0);  // the child gets them only as 0, 1, 2
  ASSERT_EQ(pipe2(in, O_CLOEXEC), 0);
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_adddup2(&fa, in[0], 0);
  posix_spawn_file_actions_adddup2(&fa, out[1], 1);
  posix_spawn_file_actions_adddup2(&fa, out[1], 2);
  char* argv[] = {const_cast<char*>(STREAM_FD_PROBE), const_cast<char*>("24"), nullptr};
  pid_t pid = 0;
  ASSERT_EQ(posix_spawn(&pid, STREAM_FD_PROBE, &fa, nullptr, argv, environ), 0);
  posix_spawn_file_actions_destroy(&fa);
  close(out[1]);
  close(in[0]);
  const std::string hello = LineWithin(out[0], 20);
  ASSERT_EQ(hello.rfind("port ", 0), 0u) << hello;
  const int port = std::stoi(hello.substr(5));
  std::vector<int> fds;
  for (int k = 0; k < 40; ++k) fds.push_back(ConnectLoopback(port, true));  // ~20 fit
  std::this_thread::sleep_for(std::chrono::seconds(1));
  const double cpu0 = CpuSeconds(pid);
  std::this_thread::sleep_for(std::chrono::seconds(2));
  const double cpu = CpuSeconds(pid) - cpu0;
  std::printf("%.2f CPU seconds in 2 s out of file descriptors\n", cpu);
  EXPECT_LT(cpu, 0.2) << "CPU seconds in 2 s out of file descriptors";
  for (int k = 0; k < 30; ++k) close(fds[static_cast<size_t>(k)]);
  EXPECT_THAT(LineWithin(fds.back(), 5), HasSubstr(R"("class":"VERSION")"));
  for (size_t k = 30; k < fds.size(); ++k) close(fds[k]);
  close(in[1]);  // the probe ends when its input closes
  std::string log;
  for (char b[4096];;) {
    const ssize_t n = read(out[0], b, sizeof b);
    if (n <= 0) break;
    log.append(b, static_cast<size_t>(n));
  }
  close(out[0]);
  int status = 0;
  ASSERT_EQ(waitpid(pid, &status, 0), pid);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << log;
  int warnings = 0;
  for (size_t at = 0;
       (at = log.find("cannot accept a connection", at)) != std::string::npos; ++at)
    ++warnings;
  EXPECT_EQ(warnings, 1) << log;
  EXPECT_THAT(log, HasSubstr("Too many open files"));
}

}  // namespace
}  // namespace tensorcal::daemon
