// The daemon's stream: a TCP server of newline-delimited JSON.
#include "daemon/stream_server.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <spdlog/spdlog.h>
#include <sys/eventfd.h>
#include <sys/socket.h>
#include <sys/uio.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <nlohmann/json.hpp>

namespace tensorcal::daemon {
namespace {

// Well above the 128 a burst of connecting clients needs; the kernel caps it at
// net.core.somaxconn (4096 on Debian 12).
constexpr int kListenBacklog = 512;
constexpr size_t kReadPerPass = 16384;  // bytes read from one client per poll pass
constexpr size_t kLinesPerWrite = 64;   // lines per sendmsg (IOV_MAX is 1024)
constexpr int kWritesPerPass = 4;       // sendmsg calls per client per poll pass
constexpr size_t kMaxCommand = 4096;    // a longer line is not a command
constexpr int kAcceptsPerPass = 64;
constexpr auto kWarnEvery = std::chrono::minutes(1);

}  // namespace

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
  if (max_clients < 1) {
    *error = "max_clients must be ≥ 1";
    return false;
  }
  if (accept_backoff_ms < 10 || accept_backoff_ms > 10000) {
    *error = "accept_backoff_ms must be in 10..10000";
    return false;
  }
  return true;
}

StreamServer::StreamServer(StreamOptions o, StatusFn status, StartFn start)
    : o_(std::move(o)),
      status_(std::move(status)),
      start_(std::move(start)),
      version_(std::make_shared<const std::string>(o_.version_line + '\n')),
      unknown_command_(
          std::make_shared<const std::string>(rig::UnknownCommandLine() + '\n')),
      too_long_(std::make_shared<const std::string>(rig::CommandTooLongLine(kMaxCommand) +
                                                    '\n')) {}

StreamServer::Client::~Client() { close(fd); }

Result<std::unique_ptr<StreamServer>> StreamServer::Start(const StreamOptions& o,
                                                          StatusFn status,
                                                          StartFn start) {
  std::string why;
  if (!o.IsValid(&why)) return Error("stream: " + why);
  std::unique_ptr<StreamServer> s(
      new StreamServer(o, std::move(status), std::move(start)));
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
      listen(s->listen_fd_, kListenBacklog) != 0) {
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
  clients_.clear();
  if (listen_fd_ >= 0) close(listen_fd_);
  if (wake_fd_ >= 0) close(wake_fd_);
}

size_t StreamServer::clients() const {
  std::lock_guard<std::mutex> l(mu_);
  return clients_.size();
}

void StreamServer::Enqueue(Client& c, const Text& line) {
  if (!Room(c)) {
    ++c.dropped;
    ++c.unreported;
    ++dropped_;
    return;
  }
  if (c.unreported > 0) {  // the client caught up: tell it what it lost
    c.queue.push_back(
        std::make_shared<const std::string>(rig::DroppedLine(c.unreported) + '\n'));
    c.unreported = 0;
    ++c.held;
  }
  c.queue.push_back(line);
  ++c.held;
}

void StreamServer::Publish(const std::string& line) {
  Publish(std::span<const std::string>(&line, 1));
}

void StreamServer::Publish(std::span<const std::string> lines) {
  // The copies with their newline are made before taking the lock, once for all
  // clients.
  std::vector<Text> texts;
  texts.reserve(lines.size());
  for (const std::string& line : lines) {
    auto t = std::make_shared<std::string>();
    t->reserve(line.size() + 1);
    t->append(line).push_back('\n');
    texts.push_back(std::move(t));
  }
  {
    std::lock_guard<std::mutex> l(mu_);
    for (const std::unique_ptr<Client>& c : clients_) {
      for (const Text& t : texts) Enqueue(*c, t);
    }
  }
  const uint64_t one = 1;
  (void)!write(wake_fd_, &one, sizeof one);
}

void StreamServer::Reply(Client& c, Text line) {
  std::lock_guard<std::mutex> l(mu_);
  c.queue.push_back(std::move(line));
  ++c.held;
}

bool StreamServer::Flush(Client& c) {
  for (int writes = 0; writes < kWritesPerPass; ++writes) {
    if (c.sending.empty()) {  // take the next lines; the socket is written unlocked
      std::lock_guard<std::mutex> l(mu_);
      while (!c.queue.empty() && c.sending.size() < kLinesPerWrite) {
        c.sending.push_back(std::move(c.queue.front()));
        c.queue.pop_front();
      }
    }
    if (c.sending.empty()) return true;
    iovec iov[kLinesPerWrite];
    size_t n_iov = 0;
    for (const Text& t : c.sending) {
      const size_t skip = n_iov == 0 ? c.offset : 0;
      iov[n_iov++] = {const_cast<char*>(t->data()) + skip, t->size() - skip};
    }
    msghdr m{};
    m.msg_iov = iov;
    m.msg_iovlen = n_iov;
    ssize_t n = sendmsg(c.fd, &m, MSG_NOSIGNAL | MSG_DONTWAIT);
    if (n < 0) return errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR;
    uint64_t retired = 0;
    while (n > 0) {
      const size_t left = c.sending.front()->size() - c.offset;
      if (static_cast<size_t>(n) < left) {
        c.offset += static_cast<size_t>(n);
        break;
      }
      n -= static_cast<ssize_t>(left);
      c.offset = 0;
      c.sending.pop_front();
      ++retired;
    }
    {
      std::lock_guard<std::mutex> l(mu_);
      c.held -= retired;
      c.sent += retired;
    }
    if (!c.sending.empty()) return true;  // the socket is full: wait for POLLOUT
  }
  return true;
}

// {"cmd":"start_session","token":…}: the one command that acts on the rig.
void StreamServer::Control(Client& c, const nlohmann::json& cmd) {
  const auto it = cmd.find("token");
  const std::string token =
      it != cmd.end() && it->is_string() ? it->get<std::string>() : "";
  unsigned char diff = token.size() == o_.control_token.size() ? 0 : 1;
  for (size_t k = 0; k < token.size() && k < o_.control_token.size(); ++k)
    diff |= static_cast<unsigned char>(token[k] ^ o_.control_token[k]);
  std::string refused;
  if (o_.control_token.empty() || !start_) {
    refused = "start_session: no [stream] control_token_file: control commands are off";
  } else if (token.empty() || diff != 0) {
    refused = "start_session: wrong control token";
  }
  if (!refused.empty()) {
    spdlog::warn("stream: {} (refused)", refused);
    Reply(c, std::make_shared<const std::string>(rig::ErrorLine(refused) + '\n'));
    return;
  }
  spdlog::info(
      "stream: start_session with the control token: starting the configured "
      "session");
  start_();
  Reply(c, std::make_shared<const std::string>(
               R"({"class":"CONTROL","cmd":"start_session","result":"requested"})"
               "\n"));
}

void StreamServer::Command(Client& c, const std::string& line) {
  const nlohmann::json cmd = nlohmann::json::parse(line, nullptr, false);
  if (cmd.is_object() && cmd.contains("cmd") && cmd["cmd"] == "start_session") {
    Control(c, cmd);
    return;
  }
  if (!cmd.is_object() || cmd.value("cmd", "") != "status") {
    Reply(c, unknown_command_);
    return;
  }
  uint64_t sent, dropped;
  {
    std::lock_guard<std::mutex> l(mu_);
    sent = c.sent;
    dropped = c.dropped;
  }
  const rig::ClientReport mine{.sent = sent,
                               .dropped = dropped,
                               .queued = c.held.load(),
                               .clients = clients_.size()};
  const rig::StatusReport daemon = status_ ? status_() : rig::StatusReport{};
  Reply(c, std::make_shared<const std::string>(rig::StatusLine(daemon, mine) + '\n'));
}

// Answers the complete command lines in c.in while the client's queue has room;
// the rest waits there (bounded by one pass's read) for the client to read.
void StreamServer::Commands(Client& c) {
  size_t start = 0;
  while (Room(c)) {
    const size_t nl = c.in.find('\n', start);
    if (nl == std::string::npos) break;
    if (c.discarding) {
      c.discarding = false;
    } else {
      Command(c, c.in.substr(start, nl - start));
    }
    start = nl + 1;
  }
  c.in.erase(0, start);
  if (c.in.size() > kMaxCommand && c.in.find('\n') == std::string::npos) {
    c.in.clear();  // not a command: skip to its end, and say so once
    if (!c.discarding) Reply(c, too_long_);
    c.discarding = true;
  }
}

bool StreamServer::Read(Client& c) {
  Commands(c);  // what an earlier pass left for lack of room
  for (size_t got = 0; got < kReadPerPass && Room(c);) {
    char buf[4096];
    const ssize_t n = recv(c.fd, buf, sizeof buf, MSG_DONTWAIT);
    if (n == 0) return false;
    if (n < 0) return errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR;
    got += static_cast<size_t>(n);
    c.in.append(buf, static_cast<size_t>(n));
    Commands(c);
  }
  return true;
}

void StreamServer::BackOff(int error) {
  const auto now = std::chrono::steady_clock::now();
  paused_until_ = now + std::chrono::milliseconds(o_.accept_backoff_ms);
  ++unwarned_failures_;
  ++refused_;
  if (warned_ && now - warned_at_ < kWarnEvery) return;
  spdlog::warn(
      "stream: cannot accept a connection: {} ({} time(s) since the last warning); "
      "not accepting for {} ms at a time (raise LimitNOFILE or lower "
      "stream max_clients)",
      std::strerror(error), unwarned_failures_, o_.accept_backoff_ms);
  warned_ = true;
  warned_at_ = now;
  unwarned_failures_ = 0;
}

void StreamServer::Accept() {
  for (int k = 0; k < kAcceptsPerPass; ++k) {
    const int fd = accept4(listen_fd_, nullptr, nullptr, SOCK_NONBLOCK | SOCK_CLOEXEC);
    if (fd < 0) {
      if (errno == ECONNABORTED || errno == EINTR) continue;
      if (errno == EMFILE || errno == ENFILE || errno == ENOBUFS || errno == ENOMEM) {
        BackOff(errno);
      }
      return;  // EAGAIN: none left
    }
    if (clients_.size() >= o_.max_clients) {
      const std::string no = rig::TooManyClientsLine(o_.max_clients) + '\n';
      (void)!send(fd, no.data(), no.size(), MSG_NOSIGNAL | MSG_DONTWAIT);
      close(fd);
      ++refused_;
      continue;
    }
    auto c = std::make_unique<Client>(fd);
    c->queue.push_back(version_);
    c->held = 1;
    std::lock_guard<std::mutex> l(mu_);
    clients_.push_back(std::move(c));
  }
}

int StreamServer::PollSet(std::vector<pollfd>* fds) {
  const auto now = std::chrono::steady_clock::now();
  const bool paused = now < paused_until_;
  fds->clear();
  fds->push_back({wake_fd_, POLLIN, 0});
  fds->push_back({paused ? -1 : listen_fd_, POLLIN, 0});  // poll skips a negative fd
  for (const std::unique_ptr<Client>& c : clients_) {
    const short events =
        static_cast<short>((Room(*c) ? POLLIN : 0) | (c->held.load() > 0 ? POLLOUT : 0));
    fds->push_back({c->fd, events, 0});
  }
  if (!paused) return 200;
  const auto left =
      std::chrono::duration_cast<std::chrono::milliseconds>(paused_until_ - now).count();
  return static_cast<int>(std::clamp<int64_t>(left + 1, 1, 200));
}

void StreamServer::Serve(const std::vector<pollfd>& fds) {
  std::vector<size_t> gone;
  for (size_t k = 0; k < clients_.size(); ++k) {
    Client& c = *clients_[k];
    const pollfd& p = fds[2 + k];
    bool alive = true;
    if (p.revents & (POLLIN | POLLHUP | POLLERR)) alive = Read(c);
    // A client polled for POLLOUT and not ready stays full; one that was idle at
    // poll time may have been given lines since.
    if (alive && ((p.revents & (POLLOUT | POLLERR)) || !(p.events & POLLOUT))) {
      alive = Flush(c);
    }
    if (!alive) gone.push_back(k);
  }
  if (gone.empty()) return;
  std::vector<std::unique_ptr<Client>> dead;  // freed (queues, fds) after unlocking
  std::lock_guard<std::mutex> l(mu_);
  for (const size_t k : gone) dead.push_back(std::move(clients_[k]));
  std::erase(clients_, nullptr);
}

void StreamServer::Run() {
  std::vector<pollfd> fds;
  while (!stop_) {
    const int timeout = PollSet(&fds);
    if (poll(fds.data(), fds.size(), timeout) < 0 && errno != EINTR) {
      spdlog::error("stream: poll: {}", std::strerror(errno));
      break;
    }
    if (fds[0].revents & POLLIN) {
      uint64_t n;
      (void)!read(wake_fd_, &n, sizeof n);
    }
    Serve(fds);
    if (fds[1].revents & POLLIN) Accept();
  }
}

}  // namespace tensorcal::daemon
