// The daemon's stream: a TCP server of newline-delimited JSON (docs/stream.md, as
// gpsd does). A VERSION line on connect; STATUS when a client sends
// {"cmd":"status"}; every published line to every client; with a control token,
// {"cmd":"start_session","token":…} asks the daemon to start its configured
// session now (answered with a CONTROL line, refused with an ERROR line, logged).
//
// A client can cost the daemon only its own bounded queue:
// - Publish() never blocks: each client has a queue of at most client_queue
//   lines, and a client that does not keep up loses lines (counted, reported to
//   it in a DROPPED line when it catches up and in its STATUS), never slowing
//   acquisition or the other clients.
// - Replies to commands count against the same bound. While a client's queue is
//   full the server stops reading its commands, so a client that sends and never
//   reads fills its own socket buffers, not the daemon's memory.
// - Each poll pass reads at most 16 KiB and writes at most 256 lines per client,
//   so one flooding client cannot starve the others.
// - At most max_clients connections; the next ones get one ERROR line and are
//   closed. Out of file descriptors, the server logs it (at most once a minute)
//   and stops accepting for accept_backoff_ms instead of spinning.
//
// Threading: the server runs one thread of its own, which alone reads, parses
// and writes sockets, and never while holding the lock. Publish() and the
// counters may be used from any thread: Publish() holds the lock only to append
// shared line pointers to each client's queue (O(clients × lines) pointer pushes).
//
// Example:
//   StreamOptions o;
//   o.listen = "127.0.0.1:0";
//   auto s = StreamServer::Start(o, [] { return rig::StatusReport{.session = "idle"}; });
//   if (!s) return Error(s.error());
//   (*s)->Publish(R"({"class":"TENSOR","seq":1})");  // no newline: the server adds it
#pragma once

#include <poll.h>

#include <atomic>
#include <chrono>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <span>
#include <string>
#include <thread>
#include <vector>

#include "common/result.h"
#include "rig/lines.h"

namespace tensorcal::daemon {

struct StreamOptions {
  std::string listen = "127.0.0.1:4850";  // ADDRESS:PORT; port 0 picks a free one
  size_t client_queue = 1024;  // lines held per client, published lines and replies alike
  size_t max_clients = 64;     // connections beyond this are refused with an ERROR line
  int accept_backoff_ms = 500;  // out of file descriptors: stop accepting this long
  std::string version_line = R"({"class":"VERSION","release":"tensorcal","proto":1})";
  // The token of {"cmd":"start_session","token":…} ([stream] control_token_file);
  // "" : that command is refused.
  std::string control_token{};
  bool IsValid(std::string* error) const;
};

class StreamServer {
 public:
  // status() returns what the daemon's STATUS says; the server adds the asking
  // client's own counters and formats the line with rig::StatusLine. It is
  // called on the server's thread, without the server's lock held; null: an
  // idle daemon with nothing to report.
  using StatusFn = std::function<rig::StatusReport()>;
  // start(): a client sent start_session with the control token. Called on the
  // server's thread; it only asks (the daemon's loop starts the session).
  using StartFn = std::function<void()>;
  static Result<std::unique_ptr<StreamServer>> Start(const StreamOptions& options,
                                                     StatusFn status,
                                                     StartFn start = nullptr);
  ~StreamServer();
  int port() const { return port_; }
  void Publish(const std::string& line);
  // Many lines under one lock and one wake-up (a block's frames).
  void Publish(std::span<const std::string> lines);
  size_t clients() const;
  uint64_t dropped() const { return dropped_.load(); }
  // Connections refused: over max_clients, or accept() failing (out of fds).
  uint64_t refused() const { return refused_.load(); }

 private:
  // One line with its newline, shared by every queue it is in.
  using Text = std::shared_ptr<const std::string>;
  // One connection. Held by unique_ptr so that growing the list moves a pointer
  // and never copies (or throws while moving) a queue.
  struct Client {
    explicit Client(int f) : fd(f) {}
    ~Client();
    Client(const Client&) = delete;
    Client& operator=(const Client&) = delete;
    const int fd;
    // The server's thread only:
    std::string in;            // the partial command line
    bool discarding = false;   // inside an over-long line: skip to its newline
    std::deque<Text> sending;  // lines taken from queue, being written
    size_t offset = 0;         // bytes of sending.front() already written
    // Under mu_ (held also read without it, hence atomic):
    std::deque<Text> queue;       // lines not yet taken for writing
    std::atomic<size_t> held{0};  // queue + sending: what counts against the bound
    uint64_t sent = 0, dropped = 0, unreported = 0;
  };
  StreamServer(StreamOptions o, StatusFn status, StartFn start);
  void Run();
  // Fills fds (the eventfd, the listen socket or -1 while backing off, then one
  // per client) and returns poll's timeout in ms.
  int PollSet(std::vector<pollfd>* fds);
  void Serve(const std::vector<pollfd>& fds);
  void Accept();
  void BackOff(int error);
  bool Room(const Client& c) const { return c.held.load() < o_.client_queue; }
  void Enqueue(Client& c, const Text& line);  // under mu_
  void Reply(Client& c, Text line);
  bool Read(Client& c);  // false: the peer closed
  void Commands(Client& c);
  void Command(Client& c, const std::string& line);
  void Control(Client& c, const nlohmann::json& cmd);  // start_session
  bool Flush(Client& c);                               // false: drop the client

  StreamOptions o_;
  StatusFn status_;
  StartFn start_;
  Text version_, unknown_command_, too_long_;
  int listen_fd_ = -1, wake_fd_ = -1, port_ = 0;
  mutable std::mutex mu_;
  std::vector<std::unique_ptr<Client>> clients_;  // written by the server's thread only
  std::atomic<uint64_t> dropped_{0}, refused_{0};
  std::chrono::steady_clock::time_point paused_until_{}, warned_at_{};
  uint64_t unwarned_failures_ = 0;  // accept() failures since the last warning
  bool warned_ = false;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

}  // namespace tensorcal::daemon
