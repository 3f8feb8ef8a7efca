// The daemon's stream: a TCP server of newline-delimited JSON.
#include "daemon/stream_server.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/eventfd.h>
#include <sys/socket.h>
#include <sys/uio.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <nlohmann/json.hpp>

namespace tensorcal::daemon {

bool StreamOptions::IsValid(std::string* error) const {
  const size_t colon = listen.rfind(':');
  if (colon == std::string::npos || colon == 0) {
    *error = "listen must be ADDRESS:PORT";
    return false;
  }
  if (client_queue < 16) {
    *error = "client_queue must be ≥ 16";
    return false;
  }
  return true;
}

Result<std::unique_ptr<StreamServer>> StreamServer::Start(
    const StreamOptions& o, std::function<std::string()> status) {
  std::string why;
  if (!o.IsValid(&why)) return Error("stream: " + why);
  std::unique_ptr<StreamServer> s(new StreamServer(o, std::move(status)));
  const size_t colon = o.listen.rfind(':');
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<uint16_t>(std::atoi(o.listen.c_str() + colon + 1)));
  if (inet_pton(AF_INET, o.listen.substr(0, colon).c_str(), &a.sin_addr) != 1) {
    return Error("stream: " + o.listen + ": not an IPv4 address");
  }
  s->listen_fd_ = socket(AF_INET, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  const int one = 1;
  setsockopt(s->listen_fd_, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
  if (bind(s->listen_fd_, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0 ||
      listen(s->listen_fd_, 16) != 0) {
    return Error("stream: cannot listen on " + o.listen + ": " + std::strerror(errno));
  }
  socklen_t len = sizeof a;
  getsockname(s->listen_fd_, reinterpret_cast<sockaddr*>(&a), &len);
  s->port_ = ntohs(a.sin_port);
  s->wake_fd_ = eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
  s->thread_ = std::thread([p = s.get()] { p->Run(); });
  return s;
}

StreamServer::~StreamServer() {
  stop_ = true;
  const uint64_t one = 1;
  if (wake_fd_ >= 0) (void)!write(wake_fd_, &one, sizeof one);
  if (thread_.joinable()) thread_.join();
  for (Client& c : clients_) close(c.fd);
  if (listen_fd_ >= 0) close(listen_fd_);
  if (wake_fd_ >= 0) close(wake_fd_);
}

size_t StreamServer::clients() const {
  std::lock_guard<std::mutex> l(mu_);
  return clients_.size();
}

void StreamServer::Enqueue(Client& c, const std::string& line) {
  if (c.queue.size() >= o_.client_queue) {
    ++c.dropped;
    ++c.unreported;
    ++dropped_;
    return;
  }
  if (c.unreported > 0) {  // the client caught up: tell it what it lost
    c.queue.push_back(R"({"class":"DROPPED","lines":)" + std::to_string(c.unreported) +
                      "}\n");
    c.unreported = 0;
  }
  c.queue.push_back(line + '\n');
}

void StreamServer::Publish(const std::string& line) {
  Publish(std::span<const std::string>(&line, 1));
}

void StreamServer::Publish(std::span<const std::string> lines) {
  {
    std::lock_guard<std::mutex> l(mu_);
    for (Client& c : clients_) {
      for (const std::string& line : lines) Enqueue(c, line);
    }
  }
  const uint64_t one = 1;
  (void)!write(wake_fd_, &one, sizeof one);
}

bool StreamServer::Flush(Client& c) {
  // Up to 64 queued lines per system call.
  iovec iov[64];
  while (!c.queue.empty()) {
    size_t n_iov = 0;
    for (auto it = c.queue.begin(); it != c.queue.end() && n_iov < 64; ++it, ++n_iov) {
      const size_t skip = n_iov == 0 ? c.offset : 0;
      iov[n_iov] = {const_cast<char*>(it->data()) + skip, it->size() - skip};
    }
    msghdr m{};
    m.msg_iov = iov;
    m.msg_iovlen = n_iov;
    ssize_t n = sendmsg(c.fd, &m, MSG_NOSIGNAL | MSG_DONTWAIT);
    if (n < 0) return errno == EAGAIN || errno == EWOULDBLOCK;
    while (n > 0) {  // retire what went out
      const size_t left = c.queue.front().size() - c.offset;
      if (static_cast<size_t>(n) < left) {
        c.offset += static_cast<size_t>(n);
        return true;  // the socket is full: wait for POLLOUT
      }
      n -= static_cast<ssize_t>(left);
      c.offset = 0;
      c.queue.pop_front();
      ++c.sent;
    }
  }
  return true;
}

void StreamServer::Command(Client& c, const std::string& line) {
  const nlohmann::json cmd = nlohmann::json::parse(line, nullptr, false);
  if (!cmd.is_object() || cmd.value("cmd", "") != "status") {
    c.queue.push_back(
        R"({"class":"ERROR","message":"unknown command; send {\"cmd\":\"status\"}"})"
        "\n");
    return;
  }
  nlohmann::ordered_json st;
  st["class"] = "STATUS";
  nlohmann::json daemon =
      nlohmann::json::parse(status_ ? status_() : "{}", nullptr, false);
  if (daemon.is_object()) {
    for (auto& [k, v] : daemon.items()) st[k] = v;
  }
  st["client"] = {{"sent", c.sent}, {"dropped", c.dropped}, {"queued", c.queue.size()}};
  st["clients"] = clients_.size();
  c.queue.push_back(st.dump() + "\n");
}

void StreamServer::Run() {
  std::vector<pollfd> fds;
  while (!stop_) {
    fds.clear();
    fds.push_back({wake_fd_, POLLIN, 0});
    fds.push_back({listen_fd_, POLLIN, 0});
    {
      std::lock_guard<std::mutex> l(mu_);
      for (const Client& c : clients_) {
        fds.push_back(
            {c.fd, static_cast<short>(POLLIN | (c.queue.empty() ? 0 : POLLOUT)), 0});
      }
    }
    if (poll(fds.data(), fds.size(), 200) < 0 && errno != EINTR) break;
    if (fds[0].revents & POLLIN) {
      uint64_t n;
      (void)!read(wake_fd_, &n, sizeof n);
    }
    std::lock_guard<std::mutex> l(mu_);
    if (fds[1].revents & POLLIN) {
      for (int fd; (fd = accept4(listen_fd_, nullptr, nullptr,
                                 SOCK_NONBLOCK | SOCK_CLOEXEC)) >= 0;) {
        Client c{fd, {}, {}, 0, 0, 0, 0};
        c.queue.push_back(o_.version_line + '\n');
        clients_.push_back(std::move(c));
      }
    }
    for (size_t k = 0; k < clients_.size();) {
      Client& c = clients_[k];
      bool alive = true;
      // Read commands (and notice a closed connection).
      char buf[1024];
      for (;;) {
        const ssize_t n = recv(c.fd, buf, sizeof buf, MSG_DONTWAIT);
        if (n == 0) {
          alive = false;
          break;
        }
        if (n < 0) break;
        c.in.append(buf, static_cast<size_t>(n));
        for (size_t nl; (nl = c.in.find('\n')) != std::string::npos;) {
          Command(c, c.in.substr(0, nl));
          c.in.erase(0, nl + 1);
        }
        if (c.in.size() > 4096) c.in.clear();  // not a command: drop it
      }
      alive = alive && Flush(c);
      if (!alive) {
        close(c.fd);
        clients_.erase(clients_.begin() + static_cast<std::ptrdiff_t>(k));
      } else {
        ++k;
      }
    }
  }
}

}  // namespace tensorcal::daemon
