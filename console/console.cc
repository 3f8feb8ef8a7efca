// The console process: one source (a rig's stream or an MQTT broker), one
// snapshot, one HTTP server for every browser.
#include "console/console.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <httplib.h>
#include <mosquitto.h>
#include <netdb.h>
#include <netinet/in.h>
#include <poll.h>
#include <spdlog/spdlog.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/statvfs.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstring>
#include <deque>
#include <fstream>
#include <map>
#include <mutex>
#include <regex>
#include <sstream>
#include <thread>

#include "console/console_assets.h"
#include "daemon/sinks/mqtt_sink.h"
#include "formats/html_text.h"

namespace tensorcal::console {
namespace {

using nlohmann::json;

constexpr const char* kCookie = "tensorcal_console";

double Now() {
  return std::chrono::duration<double>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

bool SplitHostPort(const std::string& s, std::string* host, int* port) {
  const size_t colon = s.rfind(':');
  if (colon == std::string::npos || colon == 0 || colon + 1 == s.size()) return false;
  std::string h = s.substr(0, colon);
  if (h.size() > 2 && h.front() == '[' && h.back() == ']') h = h.substr(1, h.size() - 2);
  const std::string p = s.substr(colon + 1);
  if (p.find_first_not_of("0123456789") != std::string::npos || p.size() > 5)
    return false;
  const int n = std::stoi(p);
  if (n > 65535) return false;
  *host = h;
  *port = n;
  return true;
}

// Equal in time independent of where they differ.
bool SameToken(const std::string& a, const std::string& b) {
  unsigned char d = a.size() == b.size() ? 0 : 1;
  for (size_t k = 0; k < a.size(); ++k) d |= a[k] ^ b[k % (b.empty() ? 1 : b.size())];
  return d == 0 && !b.empty();
}

// The value of a cookie in a Cookie header, or "".
std::string CookieValue(const std::string& header, const std::string& name) {
  std::istringstream in(header);
  for (std::string part; std::getline(in, part, ';');) {
    const size_t b = part.find_first_not_of(' ');
    if (b == std::string::npos) continue;
    part = part.substr(b);
    if (part.rfind(name + "=", 0) == 0) return part.substr(name.size() + 1);
  }
  return "";
}

// The page: the embedded template with its style, script and the snapshot at
// the time of the request (so that the first paint needs no second request).
std::string Page(const std::string& snapshot) {
  std::string html = kConsoleHtml;
  // The snapshot goes inside a <script>: "</" must not close it.
  std::string safe;
  safe.reserve(snapshot.size());
  for (size_t k = 0; k < snapshot.size(); ++k) {
    if (snapshot[k] == '<' && k + 1 < snapshot.size() && snapshot[k + 1] == '/') {
      safe += "<\\/";
      ++k;
    } else {
      safe += snapshot[k];
    }
  }
  const auto put = [&html](const std::string& key, const std::string& value) {
    const size_t at = html.find(key);
    if (at != std::string::npos) html.replace(at, key.size(), value);
  };
  put("/*CONSOLE_CSS*/", kConsoleCss);
  put("/*CONSOLE_JS*/", kConsoleJs);
  put("/*CONSOLE_STATE*/null", safe);
  return html;
}

std::string LoginPage(const std::string& message) {
  std::string html = kLoginHtml;
  const size_t at = html.find("<!--MESSAGE-->");
  if (at != std::string::npos) html.replace(at, 14, formats::HtmlEscape(message));
  return html;
}

}  // namespace

bool IsLoopbackListen(const std::string& listen) {
  std::string host;
  int port = 0;
  if (!SplitHostPort(listen, &host, &port)) return false;
  return host == "localhost" || host == "::1" || host.rfind("127.", 0) == 0;
}

bool ConsoleOptions::IsValid(std::string* error) const {
  std::string host;
  int port = 0;
  if (!SplitHostPort(listen, &host, &port))
    return *error = "--listen " + listen + ": not ADDRESS:PORT", false;
  if (connect.empty() == mqtt.empty())
    return *error =
               "give one of --connect ADDRESS:PORT (one rig) and --mqtt HOST:PORT "
               "(every rig on a broker)",
           false;
  if (!connect.empty() && !SplitHostPort(connect, &host, &port))
    return *error = "--connect " + connect + ": not ADDRESS:PORT", false;
  if (!IsLoopbackListen(listen) && token_file.empty())
    return *error = "--listen " + listen +
                    " is not a loopback address: it needs --token-file FILE (every "
                    "request must then carry the token); refusing to start",
           false;
  if (!control_token_file.empty() && connect.empty())
    return *error =
               "--control-token-file needs --connect (the command goes on the "
               "rig's stream)",
           false;
  if (!(status_every_s >= 0.1)) return *error = "status_every_s must be ≥ 0.1", false;
  if (!(snapshot_every_s >= 0.05))
    return *error = "snapshot_every_s must be ≥ 0.05", false;
  if (max_event_clients < 1) return *error = "max_event_clients must be ≥ 1", false;
  std::string why;
  if (!view.IsValid(&why)) return *error = why, false;
  return true;
}

Result<std::string> ReadTokenFile(const std::string& path) {
  struct stat st {};
  if (stat(path.c_str(), &st) != 0)
    return Error(path + ": cannot read: " + std::strerror(errno));
  if (st.st_mode & 077)
    return Error(path + ": readable by group or others (chmod 600 " + path + ")");
  std::ifstream in(path);
  std::string token;
  if (!in || !std::getline(in, token)) return Error(path + ": cannot read the token");
  while (!token.empty() && (token.back() == '\r' || token.back() == ' '))
    token.pop_back();
  if (token.size() < 16) return Error(path + ": the token is shorter than 16 characters");
  for (const char c : token) {
    if (c <= ' ' || c == ';' || c == ',' || c == '"' || c == 127)
      return Error(path + ": the token has a space, control character, ; , or \"");
  }
  return token;
}

struct Console::Impl {
  ConsoleOptions o;
  std::string token;          // "" : no token needed (loopback, no --token-file)
  std::string control_token;  // "" : no start action
  httplib::Server http;
  int port = 0;

  // Rigs, under mu.
  std::mutex mu;
  std::map<std::string, RigView> rigs;
  bool dirty = true;
  double last_tensor_s = 0;  // the newest TENSOR line parsed (the rest skipped)

  // The snapshot every page gets, under snap_mu.
  std::mutex snap_mu;
  std::condition_variable snap_cv;
  std::shared_ptr<const std::string> snapshot = std::make_shared<std::string>("{}");
  uint64_t snap_seq = 0;
  size_t event_clients = 0;

  // Commands for the stream source to send, under mu.
  std::deque<std::string> outbox;

  std::atomic<bool> stop{false};
  std::thread source, ticker, server;
  std::mutex wait_mu;
  std::condition_variable wait_cv;

  RigView& Rig(const std::string& id) {
    auto it = rigs.find(id);
    if (it == rigs.end()) it = rigs.emplace(id, RigView(id, o.view)).first;
    return it->second;
  }

  // One line from the rig `id`. TENSOR lines come at the card's output rate;
  // the page needs a few a second, so the rest are not even parsed.
  void Feed(const std::string& id, const std::string& line) {
    const double now = Now();
    if (line.rfind("{\"class\":\"TENSOR\"", 0) == 0) {
      if (now - last_tensor_s < 0.1) return;
      last_tensor_s = now;
    }
    std::lock_guard<std::mutex> l(mu);
    try {
      Rig(id).Feed(line, now);
    } catch (const std::exception& e) {  // a line no rig sends: never the console's end
      spdlog::warn("console: rig {}: a line skipped: {}", id, e.what());
    }
    dirty = true;
  }

  void Link(const std::string& id, bool up, const std::string& why) {
    std::lock_guard<std::mutex> l(mu);
    Rig(id).SetLink(up, why, Now());
    dirty = true;
  }

  std::shared_ptr<const std::string> Snapshot() {
    std::lock_guard<std::mutex> l(snap_mu);
    return snapshot;
  }

  void Tick() {
    std::optional<double> disk;
    if (!o.disk.empty()) {
      // As df's Use%: used over what the daemon (not root) could have, so
      // 100 % is no room left for it, whatever the root reserve.
      struct statvfs v {};
      if (statvfs(o.disk.c_str(), &v) == 0 && v.f_blocks > 0) {
        const double used = static_cast<double>(v.f_blocks - v.f_bfree);
        const double room = used + static_cast<double>(v.f_bavail);
        if (room > 0) disk = 100.0 * used / room;
      }
    }
    json j;
    j["mode"] = o.mqtt.empty() ? "connect" : "mqtt";
    j["source"] = o.mqtt.empty() ? o.connect : o.mqtt;
    j["control"] = !control_token.empty();
    j["reports"] = !o.sessions_dir.empty();
    j["time"] = Now();
    json rigs_j = json::array();
    {
      std::lock_guard<std::mutex> l(mu);
      for (auto& [id, v] : rigs) {
        if (!o.disk.empty()) v.SetLocalDisk(disk, o.disk);
        v.Tick(Now());
        rigs_j.push_back(v.ToJson());
      }
      dirty = false;
    }
    j["rigs"] = rigs_j;
    auto s = std::make_shared<const std::string>(
        j.dump(-1, ' ', false, json::error_handler_t::replace));
    {
      std::lock_guard<std::mutex> l(snap_mu);
      snapshot = std::move(s);
      ++snap_seq;
    }
    snap_cv.notify_all();
  }

  void TickLoop() {
    while (!stop) {
      Tick();
      std::unique_lock<std::mutex> l(wait_mu);
      wait_cv.wait_for(l, std::chrono::duration<double>(o.snapshot_every_s),
                       [this] { return stop.load(); });
    }
  }

  // The rig's stream: connect, ask STATUS every status_every_s, read lines;
  // on any failure say why on the board and try again each second.
  void StreamLoop() {
    std::string host;
    int port_n = 0;
    SplitHostPort(o.connect, &host, &port_n);
    const std::string id = "rig";
    while (!stop) {
      addrinfo hints{}, *res = nullptr;
      hints.ai_socktype = SOCK_STREAM;
      std::string why;
      int fd = -1;
      if (const int rc =
              getaddrinfo(host.c_str(), std::to_string(port_n).c_str(), &hints, &res);
          rc != 0) {
        why = o.connect + ": " + gai_strerror(rc);
      } else {
        fd = socket(res->ai_family, SOCK_STREAM | SOCK_CLOEXEC, 0);
        if (connect(fd, res->ai_addr, res->ai_addrlen) != 0) {
          why = o.connect + ": " + std::strerror(errno);
          close(fd);
          fd = -1;
        }
        freeaddrinfo(res);
      }
      if (fd < 0) {
        Link(id, false, why);
        for (int k = 0; k < 10 && !stop; ++k)
          std::this_thread::sleep_for(std::chrono::milliseconds(100));
        continue;
      }
      spdlog::info("console: connected to {}", o.connect);
      Link(id, true, "");
      std::string buf;
      auto next_status = std::chrono::steady_clock::now();
      why = "the daemon closed the stream";
      while (!stop) {
        const auto now = std::chrono::steady_clock::now();
        std::string out;
        if (now >= next_status) {
          out = "{\"cmd\":\"status\"}\n";
          next_status =
              now + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                        std::chrono::duration<double>(o.status_every_s));
        }
        {
          std::lock_guard<std::mutex> l(mu);
          while (!outbox.empty()) {
            out += outbox.front();
            outbox.pop_front();
          }
        }
        if (!out.empty() && send(fd, out.data(), out.size(), MSG_NOSIGNAL) < 0) {
          why = std::string("send: ") + std::strerror(errno);
          break;
        }
        pollfd p{fd, POLLIN, 0};
        if (poll(&p, 1, 100) < 0 && errno != EINTR) break;
        if (!(p.revents & (POLLIN | POLLHUP | POLLERR))) continue;
        char b[65536];
        const ssize_t n = recv(fd, b, sizeof b, 0);
        if (n <= 0) {
          if (n < 0) why = std::string("recv: ") + std::strerror(errno);
          break;
        }
        buf.append(b, static_cast<size_t>(n));
        size_t start = 0;
        for (size_t nl; (nl = buf.find('\n', start)) != std::string::npos; start = nl + 1)
          Feed(id, buf.substr(start, nl - start));
        buf.erase(0, start);
        if (buf.size() > (1 << 20)) buf.clear();  // no line is that long: resync
      }
      close(fd);
      if (!stop) {
        spdlog::warn("console: {}: {}; reconnecting", o.connect, why);
        Link(id, false, why);
        std::this_thread::sleep_for(std::chrono::seconds(1));
      }
    }
  }

  // Every rig on the broker: tensorcal/+/# (retained status, session,
  // calibration, online first), each rig its own RigView by its topic level.
  void MqttLoop() {
    std::string url = o.mqtt;
    if (url.find("://") == std::string::npos)
      url = (o.ca_file.empty() ? "mqtt://" : "mqtts://") + url;
    auto addr = daemon::ParseBroker(url);
    std::string user, password;
    if (!o.credentials_file.empty()) {
      if (Status s = daemon::ReadMqttCredentials(o.credentials_file, &user, &password);
          !s) {
        spdlog::error("console: {}", s.error());
        return;
      }
    }
    mosquitto_lib_init();
    mosquitto* m = mosquitto_new(nullptr, true, this);
    mosquitto_connect_callback_set(m, [](mosquitto* m, void*, int rc) {
      if (rc == 0) mosquitto_subscribe(m, nullptr, "tensorcal/+/#", 1);
    });
    mosquitto_message_callback_set(
        m, [](mosquitto*, void* p, const mosquitto_message* msg) {
          auto* self = static_cast<Impl*>(p);
          const std::string topic = msg->topic ? msg->topic : "";
          const size_t a = topic.find('/'), b = topic.find('/', a + 1);
          if (a == std::string::npos || b == std::string::npos) return;
          self->Feed(topic.substr(a + 1, b - a - 1),
                     std::string(static_cast<const char*>(msg->payload),
                                 static_cast<size_t>(msg->payloadlen)));
        });
    if (!user.empty()) mosquitto_username_pw_set(m, user.c_str(), password.c_str());
    if (addr->tls)
      mosquitto_tls_set(m, o.ca_file.empty() ? nullptr : o.ca_file.c_str(),
                        o.ca_file.empty() ? "/etc/ssl/certs" : nullptr, nullptr, nullptr,
                        nullptr);
    bool connected = false;
    while (!stop) {
      if (!connected) {
        const int rc = mosquitto_connect(m, addr->host.c_str(), addr->port, 30);
        if (rc != MOSQ_ERR_SUCCESS) {
          spdlog::warn(
              "console: cannot connect to {}: {}", url,
              rc == MOSQ_ERR_ERRNO ? std::strerror(errno) : mosquitto_strerror(rc));
          std::this_thread::sleep_for(std::chrono::seconds(1));
          continue;
        }
        spdlog::info("console: subscribed to tensorcal/+/# on {}", url);
        connected = true;
      }
      if (const int rc = mosquitto_loop(m, 100, 1); rc != MOSQ_ERR_SUCCESS) {
        spdlog::warn("console: {}: {}; reconnecting", url, mosquitto_strerror(rc));
        std::lock_guard<std::mutex> l(mu);
        for (auto& [id, v] : rigs) v.SetLink(false, "broker " + url + ": lost", Now());
        connected = false;
        std::this_thread::sleep_for(std::chrono::seconds(1));
      }
    }
    mosquitto_disconnect(m);
    mosquitto_destroy(m);
  }

  // Who may see the page: nobody needs a token without one; else the
  // Authorization header or the login cookie. A token in the URL never counts.
  bool TokenInUrl(const httplib::Request& req) const {
    for (const auto& [k, v] : req.params) {
      if (k == "token" || k == "access_token" || k == "auth") return true;
      if (!token.empty() && SameToken(v, token)) return true;
    }
    return false;
  }
  bool Authorised(const httplib::Request& req) const {
    if (token.empty()) return true;
    const std::string auth = req.get_header_value("Authorization");
    if (auth.rfind("Bearer ", 0) == 0 && SameToken(auth.substr(7), token)) return true;
    return SameToken(CookieValue(req.get_header_value("Cookie"), kCookie), token);
  }

  void Refuse(const httplib::Request& req, httplib::Response& res,
              const std::string& why) {
    spdlog::warn("console: {} {} from {}: 401 ({})", req.method, req.path,
                 req.remote_addr, why);
    res.status = 401;
    res.set_header("WWW-Authenticate", "Bearer realm=\"tensorcal console\"");
    res.set_header("Cache-Control", "no-store");
    if (req.method == "GET" && req.path == "/") {
      res.set_content(LoginPage(why), "text/html; charset=utf-8");
    } else {
      res.set_content(json{{"error", why}}.dump() + "\n", "application/json");
    }
  }

  // A POST must come from this console's own page (or a script without a
  // browser): a cross-site form would carry the cookie.
  bool SameOrigin(const httplib::Request& req) const {
    const std::string origin = req.get_header_value("Origin");
    if (origin.empty()) return true;
    return origin == "http://" + req.get_header_value("Host");
  }

  void Routes() {
    http.set_pre_routing_handler([this](const httplib::Request& req,
                                        httplib::Response& res) {
      res.set_header("X-Content-Type-Options", "nosniff");
      res.set_header("X-Frame-Options", "DENY");
      res.set_header("Referrer-Policy", "no-referrer");
      res.set_header("Content-Security-Policy",
                     "default-src 'none'; script-src 'unsafe-inline'; style-src "
                     "'unsafe-inline'; img-src 'self' data:; connect-src 'self'; "
                     "form-action 'self'; frame-ancestors 'none'");
      if (TokenInUrl(req)) {
        Refuse(req, res,
               "a token in a URL is refused: send it in an Authorization: Bearer header "
               "or sign in with the form (a cookie)");
        return httplib::Server::HandlerResponse::Handled;
      }
      if (req.path == "/login") return httplib::Server::HandlerResponse::Unhandled;
      if (!Authorised(req)) {
        const bool given = req.has_header("Authorization") ||
                           !CookieValue(req.get_header_value("Cookie"), kCookie).empty();
        Refuse(req, res, given ? "wrong token" : "this console needs its token");
        return httplib::Server::HandlerResponse::Handled;
      }
      if (req.method == "POST" && !SameOrigin(req)) {
        res.status = 403;
        res.set_content("{\"error\":\"cross-origin request refused\"}\n",
                        "application/json");
        return httplib::Server::HandlerResponse::Handled;
      }
      return httplib::Server::HandlerResponse::Unhandled;
    });
    http.Get("/", [this](const httplib::Request&, httplib::Response& res) {
      res.set_header("Cache-Control", "no-store");
      res.set_content(Page(*Snapshot()), "text/html; charset=utf-8");
    });
    http.Get("/api/state", [this](const httplib::Request&, httplib::Response& res) {
      res.set_header("Cache-Control", "no-store");
      res.set_content(*Snapshot() + "\n", "application/json");
    });
    http.Get("/events", [this](const httplib::Request&, httplib::Response& res) {
      {
        std::lock_guard<std::mutex> l(snap_mu);
        if (event_clients >= o.max_event_clients) {
          res.status = 503;
          res.set_content("too many live pages\n", "text/plain");
          return;
        }
        ++event_clients;
      }
      res.set_header("Cache-Control", "no-store");
      auto seen = std::make_shared<uint64_t>(0);
      res.set_chunked_content_provider(
          "text/event-stream",
          [this, seen](size_t, httplib::DataSink& sink) {
            std::shared_ptr<const std::string> s;
            {
              std::unique_lock<std::mutex> l(snap_mu);
              snap_cv.wait_for(l, std::chrono::seconds(10),
                               [&] { return stop.load() || snap_seq != *seen; });
              if (stop) return false;
              if (snap_seq == *seen) {
                l.unlock();
                return sink.write(": keepalive\n\n", 13);  // through idle proxies
              }
              *seen = snap_seq;
              s = snapshot;
            }
            const std::string ev = "data: " + *s + "\n\n";
            return sink.is_writable() && sink.write(ev.data(), ev.size());
          },
          [this](bool) {
            std::lock_guard<std::mutex> l(snap_mu);
            --event_clients;
          });
    });
    http.Post("/api/ack", [this](const httplib::Request& req, httplib::Response& res) {
      const std::string rig = req.has_param("rig") ? req.get_param_value("rig") : "";
      size_t n = 0;
      {
        std::lock_guard<std::mutex> l(mu);
        for (auto& [id, v] : rigs) {
          if (!rig.empty() && id != rig) continue;
          v.Acknowledge();
          ++n;
        }
      }
      spdlog::info("console: alarms acknowledged ({}) from {}",
                   rig.empty() ? "every rig" : "rig " + rig, req.remote_addr);
      Tick();
      res.set_content(json{{"acknowledged", n}}.dump() + "\n", "application/json");
    });
    http.Post("/api/start-session", [this](const httplib::Request& req,
                                           httplib::Response& res) {
      if (control_token.empty()) {
        res.status = 403;
        res.set_content(
            "{\"error\":\"this console was started without --control-token-file\"}\n",
            "application/json");
        return;
      }
      spdlog::info("console: start of the configured session asked from {}",
                   req.remote_addr);
      {
        std::lock_guard<std::mutex> l(mu);
        outbox.push_back(json{{"cmd", "start_session"}, {"token", control_token}}.dump() +
                         "\n");
      }
      res.status = 202;
      res.set_content("{\"sent\":\"start_session\"}\n", "application/json");
    });
    http.Get("/login", [](const httplib::Request&, httplib::Response& res) {
      res.set_content(LoginPage(""), "text/html; charset=utf-8");
    });
    http.Post("/login", [this](const httplib::Request& req, httplib::Response& res) {
      const std::string given =
          req.has_param("token") ? req.get_param_value("token") : "";
      if (token.empty() || !SameToken(given, token)) {
        Refuse(req, res, "wrong token");
        res.set_content(LoginPage("wrong token"), "text/html; charset=utf-8");
        return;
      }
      res.status = 303;
      res.set_header("Location", "/");
      res.set_header("Set-Cookie", std::string(kCookie) + "=" + token +
                                       "; Path=/; HttpOnly; SameSite=Strict");
    });
    if (!o.sessions_dir.empty()) {
      http.Get(R"(/sessions/([A-Za-z0-9_.-]+)/report\.html)",
               [this](const httplib::Request& req, httplib::Response& res) {
                 const std::string name = req.matches[1];
                 std::ifstream in(o.sessions_dir + "/" + name + "/report.html");
                 if (name.find("..") != std::string::npos || !in) {
                   res.status = 404;
                   res.set_content("no report for session " + name + "\n", "text/plain");
                   return;
                 }
                 std::stringstream ss;
                 ss << in.rdbuf();
                 res.set_content(ss.str(), "text/html; charset=utf-8");
               });
    }
  }
};

Console::Console(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}

Result<std::unique_ptr<Console>> Console::Start(const ConsoleOptions& o) {
  std::string why;
  if (!o.IsValid(&why)) return Error(why);
  auto impl = std::make_unique<Impl>();
  impl->o = o;
  if (!o.token_file.empty()) {
    auto t = ReadTokenFile(o.token_file);
    if (!t) return Error("--token-file " + t.error());
    impl->token = *t;
  }
  if (!o.control_token_file.empty()) {
    auto t = ReadTokenFile(o.control_token_file);
    if (!t) return Error("--control-token-file " + t.error());
    impl->control_token = *t;
  }
  if (!o.mqtt.empty()) {
    std::string url = o.mqtt;
    if (url.find("://") == std::string::npos) url = "mqtt://" + url;
    if (auto a = daemon::ParseBroker(url); !a) return Error("--mqtt " + a.error());
  }
  std::string host;
  int port = 0;
  SplitHostPort(o.listen, &host, &port);
  Impl* p = impl.get();
  // One thread per live page (an SSE response holds its thread), plus room for
  // the plain requests.
  const size_t threads = o.max_event_clients + 8;
  p->http.new_task_queue = [threads] { return new httplib::ThreadPool(threads); };
  p->http.set_keep_alive_max_count(100);
  p->http.set_payload_max_length(64 * 1024);
  p->Routes();
  if (port == 0) {
    p->port = p->http.bind_to_any_port(host);
    if (p->port <= 0) return Error("--listen " + o.listen + ": cannot listen");
  } else {
    if (!p->http.bind_to_port(host, port))
      return Error("--listen " + o.listen + ": cannot listen: " + std::strerror(errno));
    p->port = port;
  }
  if (o.connect.empty()) {
    p->source = std::thread([p] { p->MqttLoop(); });
  } else {
    std::lock_guard<std::mutex> l(p->mu);
    p->Rig("rig");
    p->source = std::thread([p] { p->StreamLoop(); });
  }
  p->Tick();
  p->ticker = std::thread([p] { p->TickLoop(); });
  p->server = std::thread([p] { p->http.listen_after_bind(); });
  spdlog::info("console on http://{}:{}/ ({}{})", host, p->port,
               o.connect.empty() ? "every rig on " + o.mqtt : "the rig at " + o.connect,
               p->token.empty() ? "" : ", token required");
  return std::unique_ptr<Console>(new Console(std::move(impl)));
}

Console::~Console() {
  Stop();
  if (impl_->server.joinable()) impl_->server.join();
  if (impl_->ticker.joinable()) impl_->ticker.join();
  if (impl_->source.joinable()) impl_->source.join();
}

int Console::port() const { return impl_->port; }

void Console::Wait() {
  std::unique_lock<std::mutex> l(impl_->wait_mu);
  impl_->wait_cv.wait(l, [this] { return impl_->stop.load(); });
}

void Console::Stop() {
  if (impl_->stop.exchange(true)) return;
  { std::lock_guard<std::mutex> l(impl_->wait_mu); }
  { std::lock_guard<std::mutex> l(impl_->snap_mu); }
  impl_->wait_cv.notify_all();
  impl_->snap_cv.notify_all();
  impl_->http.stop();
}

}  // namespace tensorcal::console
