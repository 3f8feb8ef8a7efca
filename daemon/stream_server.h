// The daemon's stream: a TCP server of newline-delimited JSON (SPEC §9.3, as
// gpsd does). A VERSION line on connect; STATUS when a client sends
// {"cmd":"status"}; every published line to every client.
//
// Publish() never blocks: each client has a bounded queue, and a client that
// does not keep up loses lines (counted, reported to it in a DROPPED line when it
// catches up and in its STATUS), never slowing acquisition or the other clients.
//
// Threading: the server runs one thread of its own; Publish() and the counters
// may be used from any thread (a mutex held for O(clients) per line).
#pragma once

#include <atomic>
#include <deque>
#include <functional>
#include <memory>
#include <mutex>
#include <span>
#include <string>
#include <thread>
#include <vector>

#include "common/result.h"

namespace tensorcal::daemon {

struct StreamOptions {
  std::string listen = "127.0.0.1:4850";  // ADDRESS:PORT; port 0 picks a free one
  size_t client_queue = 1024;             // lines held per client
  std::string version_line = R"({"class":"VERSION","release":"tensorcal","proto":1})";
  bool IsValid(std::string* error) const;
};

class StreamServer {
 public:
  // status() returns the daemon's STATUS members as a JSON object text; the
  // server adds the asking client's own counters.
  static Result<std::unique_ptr<StreamServer>> Start(const StreamOptions& options,
                                                     std::function<std::string()> status);
  ~StreamServer();
  int port() const { return port_; }
  void Publish(const std::string& line);
  // Many lines under one lock and one wake-up (a block's frames).
  void Publish(std::span<const std::string> lines);
  size_t clients() const;
  uint64_t dropped() const { return dropped_.load(); }

 private:
  struct Client {
    int fd;
    std::string in;                 // partial command line
    std::deque<std::string> queue;  // lines not yet (wholly) sent
    size_t offset = 0;              // bytes of queue.front() already sent
    uint64_t sent = 0, dropped = 0, unreported = 0;
  };
  StreamServer(StreamOptions o, std::function<std::string()> status)
      : o_(std::move(o)), status_(std::move(status)) {}
  void Run();
  void Enqueue(Client& c, const std::string& line);  // under mu_
  bool Flush(Client& c);                             // under mu_; false: drop the client
  void Command(Client& c, const std::string& line);  // under mu_

  StreamOptions o_;
  std::function<std::string()> status_;
  int listen_fd_ = -1, wake_fd_ = -1, port_ = 0;
  mutable std::mutex mu_;
  std::vector<Client> clients_;
  std::atomic<uint64_t> dropped_{0};
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

}  // namespace tensorcal::daemon
