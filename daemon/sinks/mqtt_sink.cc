// The MQTT output: a bounded hand-off, a disk queue, and a libmosquitto client
// driven by the sink's own poll loop.
#include "daemon/sinks/mqtt_sink.h"

#include <mosquitto.h>
#include <poll.h>
#include <spdlog/spdlog.h>
#include <sys/eventfd.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstring>
#include <deque>
#include <filesystem>
#include <fstream>
#include <variant>

#include "daemon/error_throttle.h"
#include "daemon/sinks/disk_queue.h"
#include "formats/stream_json.h"

namespace tensorcal::daemon {
namespace {

using Clock = std::chrono::steady_clock;

// The topic level of a class, or nullptr for classes that are not published.
const char* TopicOf(LineClass c) {
  switch (c) {
    case LineClass::kTensor:
      return "tensor";
    case LineClass::kTmi:
      return "tmi";
    case LineClass::kStatus:
      return "status";
    case LineClass::kSession:
      return "session";
    case LineClass::kCalibration:
      return "calibration";
    case LineClass::kTarget:  // QoS 1 like the rest, not retained: each is news
      return "target";
    default:
      return nullptr;
  }
}

bool Retained(LineClass c) {
  return c == LineClass::kStatus || c == LineClass::kSession ||
         c == LineClass::kCalibration;
}

int64_t UtcNowNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

// mosquitto_lib_init once per process, before the first client.
void InitLibrary() {
  static const int rc = mosquitto_lib_init();
  if (rc != MOSQ_ERR_SUCCESS) spdlog::error("mqtt: {}", mosquitto_strerror(rc));
}

}  // namespace

bool BrokerAddress::loopback() const {
  return host == "localhost" || host == "::1" || host.starts_with("127.");
}

Result<BrokerAddress> ParseBroker(const std::string& url) {
  BrokerAddress a;
  std::string rest;
  if (url.starts_with("mqtt://")) {
    rest = url.substr(7);
  } else if (url.starts_with("mqtts://")) {
    a.tls = true;
    rest = url.substr(8);
  } else {
    return Error("broker \"" + url + "\" must start with mqtt:// or mqtts://");
  }
  size_t colon = rest.rfind(':');
  if (rest.starts_with('[')) {  // [IPv6]:PORT
    const size_t close = rest.find(']');
    if (close == std::string::npos) return Error("broker \"" + url + "\": no ]");
    a.host = rest.substr(1, close - 1);
    colon = rest.find(':', close);
  } else {
    a.host = rest.substr(0, colon);
  }
  a.port = a.tls ? 8883 : 1883;
  if (colon != std::string::npos) {
    const std::string p = rest.substr(colon + 1);
    char* end = nullptr;
    const long v = std::strtol(p.c_str(), &end, 10);
    if (p.empty() || *end != '\0' || v < 1 || v > 65535) {
      return Error("broker \"" + url + "\": port must be 1…65535");
    }
    a.port = static_cast<int>(v);
  }
  if (a.host.empty() || a.host.find('/') != std::string::npos) {
    return Error("broker \"" + url + "\": expected mqtt://HOST:PORT");
  }
  return a;
}

bool MqttOptions::IsValid(std::string* error) const {
  auto fail = [&](std::string why) {
    *error = std::move(why);
    return false;
  };
  auto addr = ParseBroker(broker);
  if (!addr) return fail(addr.error());
  if (!addr->tls && !addr->loopback() && !allow_plaintext) {
    return fail("broker " + broker + " is not on loopback: use mqtts:// (TLS), or set " +
                "allow_plaintext = true to send in clear");
  }
  if (!addr->tls && !(ca_file.empty() && cert_file.empty() && key_file.empty())) {
    return fail("ca_file, cert_file and key_file need an mqtts:// broker");
  }
  if (cert_file.empty() != key_file.empty()) {
    return fail("cert_file and key_file go together");
  }
  if (rig_id.empty() ||
      rig_id.find_first_not_of("ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz"
                               "0123456789_.-") != std::string::npos) {
    return fail("rig_id \"" + rig_id +
                "\" must be letters, digits, _ . - (a topic level)");
  }
  if (!(tensor_rate_hz >= 0)) return fail("tensor_rate_hz must be ≥ 0");
  if (!(queue_mb >= 0.0625)) return fail("queue_mb must be ≥ 0.0625 (64 KiB)");
  if (keepalive_s < 5 || keepalive_s > 3600) return fail("keepalive_s must be 5…3600");
  if (!(reconnect_min_s > 0) || !(reconnect_max_s >= reconnect_min_s)) {
    return fail("reconnect delays must be 0 < reconnect_min_s ≤ reconnect_max_s");
  }
  if (memory_lines < 16) return fail("memory_lines must be ≥ 16");
  if (max_inflight < 1 || max_inflight > 65535)
    return fail("max_inflight must be 1…65535");
  if (state_dir.empty()) return fail("state_dir is empty");
  return true;
}

bool ReadMqttOptions(const toml::table& t, const std::string& file, MqttOptions* o,
                     std::vector<std::string>* problems) {
  using Field = std::variant<bool*, std::string*, double*, int*>;
  const std::pair<const char*, Field> fields[] = {
      {"enabled", &o->enabled},
      {"broker", &o->broker},
      {"rig_id", &o->rig_id},
      {"tensor_rate_hz", &o->tensor_rate_hz},
      {"queue_mb", &o->queue_mb},
      {"ca_file", &o->ca_file},
      {"cert_file", &o->cert_file},
      {"key_file", &o->key_file},
      {"credentials_file", &o->credentials_file},
      {"allow_plaintext", &o->allow_plaintext},
      {"keepalive_s", &o->keepalive_s},
  };
  const size_t before = problems->size();
  auto problem = [&](const toml::node& n, std::string_view key, const std::string& what) {
    problems->push_back(file + ":" + std::to_string(n.source().begin.line) + ": mqtt." +
                        std::string(key) + ": " + what);
  };
  for (auto&& [k, v] : t) {
    const auto* f = std::find_if(std::begin(fields), std::end(fields),
                                 [&](const auto& e) { return k.str() == e.first; });
    if (f == std::end(fields)) {
      problem(v, k.str(), "unknown key");
      continue;
    }
    const bool ok = std::visit(
        [&](auto* out) {
          using T = std::remove_pointer_t<decltype(out)>;
          const std::optional<T> got = v.value<T>();  // an integer for a double is fine
          if (got) *out = *got;
          return got.has_value();
        },
        f->second);
    if (!ok) problem(v, k.str(), "wrong type");
  }
  std::string why;
  if (problems->size() == before && o->enabled && !o->IsValid(&why)) {
    problems->push_back(file + ":" + std::to_string(t.source().begin.line) +
                        ": mqtt: " + why);
  }
  return problems->size() == before;
}

Status ReadMqttCredentials(const std::string& path, std::string* user, std::string* pw) {
  struct stat st {};
  if (stat(path.c_str(), &st) != 0) {
    return Error("mqtt: credentials_file " + path + ": " + std::strerror(errno));
  }
  if (st.st_mode & 077) {
    char mode[8];
    std::snprintf(mode, sizeof mode, "%04o", static_cast<unsigned>(st.st_mode & 07777));
    return Error("mqtt: credentials_file " + path +
                 " may be read by group or others (mode " + mode + "): chmod 600 " +
                 path);
  }
  std::ifstream in(path);
  std::string line;
  std::getline(in, line);
  if (!line.empty() && line.back() == '\r') line.pop_back();
  const size_t colon = line.find(':');
  if (colon == std::string::npos || colon == 0) {
    return Error("mqtt: " + path + ":1: expected one line user:password");
  }
  *user = line.substr(0, colon);
  *pw = line.substr(colon + 1);
  return Status::Ok();
}

// The sink thread's state. Each connection attempt gets a fresh libmosquitto
// client: a lost connection's unacknowledged messages are then re-sent from the
// disk queue, in order, and never also by the library.
struct MqttSink::Conn {
  struct Flight {
    int mid = 0;
    DiskQueue::Pos end;
    bool acked = false;
  };
  MqttSink* sink = nullptr;
  BrokerAddress addr;
  std::string prefix;                // tensorcal/<rig_id>/
  std::string topics[kLineClasses];  // by class
  std::unique_ptr<DiskQueue> queue;
  mosquitto* mosq = nullptr;
  enum class State { kIdle, kConnecting, kConnected } state = State::kIdle;
  Clock::time_point retry_at{}, connect_started{}, next_sync{};
  double backoff_s = 0;
  std::deque<Flight> inflight;  // in send order
  size_t ack_hint = 0;          // index after the last acknowledged flight
  int refused = -1;             // CONNACK code of a refused connection
  bool just_connected = false, lost = false;
  std::string library_error;  // the last error libmosquitto logged (TLS details)
  uint64_t announced = 0;     // dropped lines already announced
  std::string logged;         // the last failure logged, and when
  Clock::time_point logged_at{};
  ErrorThrottle disk_errors;  // the queue's: a full disk fails every line
  DiskQueue::Record record;   // reused: no allocation per line sent

  ~Conn() { Close(); }
  void Close() {
    if (mosq) mosquitto_destroy(mosq);
    mosq = nullptr;
  }
  std::string Topic(const char* level) const { return prefix + level; }
  bool Send(const std::string& topic, const std::string& payload, bool retain, int* mid) {
    return mosquitto_publish(mosq, mid, topic.c_str(), static_cast<int>(payload.size()),
                             payload.data(), 1, retain) == MOSQ_ERR_SUCCESS;
  }
  std::string OnlineJson(bool online) const {
    std::string j = R"({"class":"ONLINE","rig":")" + sink->o_.rig_id + R"(","online":)" +
                    (online ? "true" : "false");
    if (online) j += R"(,"time":")" + formats::IsoTime(UtcNowNs()) + "\"";
    return j + "}";
  }
  Status Connect();
  void Lost(const std::string& why);
  void Network(short revents);
  // PUBACKs come in send order: the search starts after the last one found, so a
  // drain of a long backlog stays linear.
  void Acked(int mid) {
    for (size_t pass = 0; pass < 2; ++pass) {
      for (size_t i = pass ? 0 : ack_hint; i < inflight.size(); ++i) {
        if (inflight[i].mid == mid) {
          inflight[i].acked = true;
          ack_hint = i + 1;
          return;
        }
      }
    }
  }
  void Retire();
  bool Pump();
  void Announce();
  void Housekeeping(Clock::time_point now);
  void Absorb(Batch* batch);
};

Status MqttSink::Conn::Connect() {
  const MqttOptions& o = sink->o_;
  Close();
  refused = -1;
  just_connected = lost = false;
  library_error.clear();
  mosq = mosquitto_new(("tensorcald-" + o.rig_id).c_str(), true, this);
  if (!mosq)
    return Error("mqtt: cannot create a client: " + std::string(std::strerror(errno)));
  mosquitto_connect_callback_set(mosq, [](mosquitto*, void* p, int rc) {
    auto* c = static_cast<Conn*>(p);
    (rc == 0 ? c->just_connected : c->lost) = true;
    if (rc != 0) c->refused = rc;
  });
  mosquitto_disconnect_callback_set(
      mosq, [](mosquitto*, void* p, int) { static_cast<Conn*>(p)->lost = true; });
  mosquitto_publish_callback_set(
      mosq, [](mosquitto*, void* p, int mid) { static_cast<Conn*>(p)->Acked(mid); });
  mosquitto_log_callback_set(mosq, [](mosquitto*, void* p, int level, const char* s) {
    if (level & MOSQ_LOG_ERR) static_cast<Conn*>(p)->library_error = s;
  });
  mosquitto_max_inflight_messages_set(mosq, 0);  // the sink bounds it (max_inflight)
  const std::string will = OnlineJson(false);
  int rc = mosquitto_will_set(mosq, Topic("online").c_str(),
                              static_cast<int>(will.size()), will.data(), 1, true);
  if (rc == MOSQ_ERR_SUCCESS && !sink->user_.empty()) {
    rc = mosquitto_username_pw_set(mosq, sink->user_.c_str(), sink->password_.c_str());
  }
  if (rc == MOSQ_ERR_SUCCESS && addr.tls) {
    rc = mosquitto_tls_set(mosq, o.ca_file.empty() ? nullptr : o.ca_file.c_str(),
                           o.ca_file.empty() ? "/etc/ssl/certs" : nullptr,
                           o.cert_file.empty() ? nullptr : o.cert_file.c_str(),
                           o.key_file.empty() ? nullptr : o.key_file.c_str(), nullptr);
  }
  if (rc != MOSQ_ERR_SUCCESS)
    return Error("mqtt: " + std::string(mosquitto_strerror(rc)));
  state = State::kConnecting;
  connect_started = Clock::now();
  rc = mosquitto_connect_async(mosq, addr.host.c_str(), addr.port, o.keepalive_s);
  if (rc != MOSQ_ERR_SUCCESS) {
    Lost(rc == MOSQ_ERR_ERRNO ? std::strerror(errno) : mosquitto_strerror(rc));
  }
  return Status::Ok();
}

// A connection lost or refused: the reason in Health() and (rate-limited) the
// log, a fresh attempt after the backoff, unacknowledged lines sent again then.
void MqttSink::Conn::Lost(const std::string& why) {
  const MqttOptions& o = sink->o_;
  std::string reason = why;
  if (refused > 0)
    reason = "the broker refused the connection: " +
             std::string(mosquitto_connack_string(refused));
  if (!library_error.empty()) reason += " (" + library_error + ")";
  Close();
  state = State::kIdle;
  sink->connected_ = false;
  Retire();
  inflight.clear();
  ack_hint = 0;
  queue->Rewind();
  backoff_s = std::clamp(backoff_s * 2, o.reconnect_min_s, o.reconnect_max_s);
  retry_at = Clock::now() + std::chrono::duration_cast<Clock::duration>(
                                std::chrono::duration<double>(backoff_s));
  sink->SetFailure("broker " + o.broker + ": " + reason + "; " +
                   std::to_string(queue->records()) + " lines queued on disk");
  const auto now = Clock::now();
  if (reason != logged || now - logged_at > std::chrono::minutes(1)) {
    spdlog::warn("mqtt: broker {}: {}; retrying in {:.1f} s", o.broker, reason,
                 backoff_s);
    logged = reason;
    logged_at = now;
  }
}

// Reads, writes and keeps the connection alive; notices its end.
void MqttSink::Conn::Network(short revents) {
  int rc = MOSQ_ERR_SUCCESS;
  if (revents & (POLLIN | POLLERR | POLLHUP)) rc = mosquitto_loop_read(mosq, 1);
  if (rc == MOSQ_ERR_SUCCESS && mosquitto_want_write(mosq)) {
    rc = mosquitto_loop_write(mosq, 1);
  }
  if (rc == MOSQ_ERR_SUCCESS) rc = mosquitto_loop_misc(mosq);
  if (just_connected) {
    just_connected = false;
    state = State::kConnected;
    backoff_s = 0;
    sink->connected_ = true;
    sink->SetFailure("");
    logged.clear();
    spdlog::info("mqtt: connected to {}; {} lines to send", sink->o_.broker,
                 queue->records());
    int mid = 0;
    if (!Send(Topic("online"), OnlineJson(true), true, &mid)) lost = true;
  }
  if (rc != MOSQ_ERR_SUCCESS || lost) {
    Lost(rc == MOSQ_ERR_ERRNO     ? std::strerror(errno)
         : rc != MOSQ_ERR_SUCCESS ? mosquitto_strerror(rc)
                                  : "connection lost");
  }
}

// Lines the broker acknowledged, in order, leave the queue.
void MqttSink::Conn::Retire() {
  while (!inflight.empty() && inflight.front().acked) {
    queue->Ack(inflight.front().end);
    inflight.pop_front();
    ++sink->acked_;
    ack_hint = ack_hint > 0 ? ack_hint - 1 : 0;
  }
}

// More lines go out, up to max_inflight. True when every queued line is out
// (nothing to do until more lines or PUBACKs come).
bool MqttSink::Conn::Pump() {
  Retire();
  for (;;) {
    if (inflight.size() >= static_cast<size_t>(sink->o_.max_inflight)) break;
    if (!queue->Next(&record)) {
      sink->queued_ = queue->records();
      return true;
    }
    // The class byte comes from a file: an empty record, or a class outside the
    // table, has no topic and is refused like a class without one.
    const size_t k = record.payload.empty()
                         ? std::size(topics)
                         : static_cast<unsigned char>(record.payload[0]);
    const bool known = k < std::size(topics) && !topics[k].empty();
    int mid = 0;
    const int rc = known ? mosquitto_publish(mosq, &mid, topics[k].c_str(),
                                             static_cast<int>(record.payload.size() - 1),
                                             record.payload.data() + 1, 1,
                                             Retained(static_cast<LineClass>(k)))
                         : MOSQ_ERR_INVAL;
    if (rc != MOSQ_ERR_SUCCESS) {
      Lost(rc == MOSQ_ERR_ERRNO ? std::strerror(errno) : mosquitto_strerror(rc));
      return false;
    }
    inflight.push_back({mid, record.pos, false});
  }
  sink->queued_ = queue->records();
  return false;
}

// Lines lost since the last announcement, told to the subscribers.
void MqttSink::Conn::Announce() {
  const uint64_t total = sink->memory_dropped_ + queue->dropped() + queue->failed();
  if (total == announced) return;
  const std::string j = R"({"class":"DROPPED","rig":")" + sink->o_.rig_id +
                        R"(","time":")" + formats::IsoTime(UtcNowNs()) + R"(","lines":)" +
                        std::to_string(total - announced) + R"(,"total":)" +
                        std::to_string(total) + "}";
  int mid = 0;
  if (Send(Topic("dropped"), j, false, &mid)) announced = total;
}

void MqttSink::Conn::Housekeeping(Clock::time_point now) {
  if (state == State::kConnecting &&
      now - connect_started > std::chrono::seconds(10 + sink->o_.keepalive_s)) {
    Lost("no answer from the broker");
  }
  if (state == State::kIdle && now >= retry_at) {
    if (Status s = Connect(); !s) {
      state = State::kIdle;
      Lost(s.error());
    }
  }
  if (now < next_sync) return;
  next_sync = now + std::chrono::seconds(1);
  if (Status s = queue->Sync(); !s) {
    if (auto line = disk_errors.Note(s.error())) spdlog::warn("mqtt: {}", *line);
  }
  sink->disk_dropped_ = queue->dropped() + queue->failed();
  sink->queued_ = queue->records();
  if (state == State::kConnected) Announce();
}

// Lines handed over by Publish() go to disk first: the whole batch with one
// write, before any of it is sent.
void MqttSink::Conn::Absorb(Batch* batch) {
  if (batch->ends.empty()) return;
  auto failed = [&](const Status& s) {
    sink->SetFailure(s.error());
    if (auto line = disk_errors.Note(s.error())) spdlog::warn("mqtt: {}", *line);
  };
  size_t start = 0;
  for (const size_t end : batch->ends) {
    if (Status s = queue->Append({batch->bytes.data() + start, end - start}); !s) {
      ++sink->memory_dropped_;
      failed(s);
    }
    start = end;
  }
  if (Status s = queue->Flush(); !s) failed(s);
  batch->bytes.clear();
  batch->ends.clear();
  sink->disk_dropped_ = queue->dropped() + queue->failed();
  sink->queued_ = queue->records();
}

MqttSink::MqttSink(MqttOptions o) : o_(std::move(o)), conn_(std::make_unique<Conn>()) {}

Result<std::unique_ptr<MqttSink>> MqttSink::Start(const MqttOptions& o) {
  std::string why;
  if (!o.IsValid(&why)) return Error("mqtt: " + why);
  InitLibrary();
  std::unique_ptr<MqttSink> s(new MqttSink(o));
  if (!o.credentials_file.empty()) {
    if (Status st = ReadMqttCredentials(o.credentials_file, &s->user_, &s->password_);
        !st) {
      return Error(st.error());
    }
  }
  for (const std::string* f : {&o.ca_file, &o.cert_file, &o.key_file}) {
    if (!f->empty() && access(f->c_str(), R_OK) != 0) {
      return Error("mqtt: " + *f + ": " + std::strerror(errno));
    }
  }
  s->conn_->sink = s.get();
  s->conn_->addr = *ParseBroker(o.broker);
  s->conn_->prefix = "tensorcal/" + o.rig_id + "/";
  for (size_t k = 0; k < std::size(s->conn_->topics); ++k) {
    if (const char* level = TopicOf(static_cast<LineClass>(k))) {
      s->conn_->topics[k] = s->conn_->prefix + level;
    }
  }
  DiskQueueOptions q;
  q.dir = (std::filesystem::path(o.state_dir) / "mqtt-queue").string();
  q.max_bytes = static_cast<uint64_t>(o.queue_mb * 1024 * 1024);
  auto queue = DiskQueue::Open(q);
  if (!queue) return Error("mqtt: " + queue.error());
  if ((*queue)->corrupt() > 0) {
    spdlog::warn("mqtt: {}: {} torn records cut off (a stop during a write)", q.dir,
                 (*queue)->corrupt());
  }
  s->conn_->queue = std::move(*queue);
  s->queued_ = s->conn_->queue->records();
  s->SetFailure("connecting to " + o.broker);
  s->wake_fd_ = eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
  if (s->wake_fd_ < 0)
    return Error("mqtt: eventfd: " + std::string(std::strerror(errno)));
  s->thread_ = std::thread([p = s.get()] { p->Run(); });
  return s;
}

MqttSink::~MqttSink() {
  stop_ = true;
  const uint64_t one = 1;
  if (wake_fd_ >= 0) (void)!write(wake_fd_, &one, sizeof one);
  if (thread_.joinable()) thread_.join();
  if (wake_fd_ >= 0) close(wake_fd_);
}

void MqttSink::SetFailure(std::string why) {
  std::lock_guard<std::mutex> l(health_mu_);
  why_ = std::move(why);
}

SinkHealth MqttSink::Health() const {
  SinkHealth h;
  {
    std::lock_guard<std::mutex> l(health_mu_);
    h.ok = why_.empty();
    h.why = why_;
  }
  h.dropped = memory_dropped_ + disk_dropped_;
  return h;
}

void MqttSink::Publish(std::span<const Line> lines) {
  const int64_t period =
      o_.tensor_rate_hz > 0 ? static_cast<int64_t>(1e9 / o_.tensor_rate_hz) : 0;
  bool wake = false;
  {
    std::lock_guard<std::mutex> l(mu_);
    const bool was_empty = pending_.ends.empty();  // else a wake-up is on its way
    for (const Line& line : lines) {
      if (!TopicOf(line.cls)) continue;
      if (line.cls == LineClass::kTensor && period > 0) {
        // A tenth of a period of slack, so that jitter does not halve the rate;
        // on the grid while the frames keep up, re-anchored after a gap.
        if (line.utc_ns + period / 10 <= next_tensor_ns_) continue;
        next_tensor_ns_ = line.utc_ns - next_tensor_ns_ < period
                              ? next_tensor_ns_ + period
                              : line.utc_ns + period;
      }
      if (pending_.ends.size() >= o_.memory_lines) {
        ++memory_dropped_;
        continue;
      }
      pending_.bytes += static_cast<char>(line.cls);
      pending_.bytes += line.json;
      pending_.ends.push_back(pending_.bytes.size());
    }
    wake = was_empty && !pending_.ends.empty();
  }
  const uint64_t one = 1;
  if (wake) (void)!write(wake_fd_, &one, sizeof one);
}

void MqttSink::Run() {
  constexpr auto kRound = std::chrono::milliseconds(50);
  Conn& c = *conn_;
  Batch batch;
  Clock::time_point stop_by{}, round_at{};
  bool idle = false;  // the last round left nothing to send
  for (;;) {
    // Caught up: wait for the round's time, so that a round takes a batch of
    // lines and of PUBACKs instead of waking for each (see the header).
    if (idle && !stop_) std::this_thread::sleep_until(round_at + kRound);
    const int sock = c.mosq ? mosquitto_socket(c.mosq) : -1;
    pollfd fds[2] = {{wake_fd_, POLLIN, 0}, {sock, POLLIN, 0}};
    if (sock >= 0 && mosquitto_want_write(c.mosq)) fds[1].events |= POLLOUT;
    if (poll(fds, sock >= 0 ? 2 : 1, 100) < 0 && errno != EINTR) break;
    round_at = Clock::now();
    uint64_t n;
    if (fds[0].revents & POLLIN) (void)!read(wake_fd_, &n, sizeof n);
    {
      std::lock_guard<std::mutex> l(mu_);
      std::swap(batch, pending_);
    }
    c.Absorb(&batch);
    if (c.mosq) c.Network(sock >= 0 ? fds[1].revents : 0);
    idle =
        c.state == Conn::State::kConnected && c.Pump() && !mosquitto_want_write(c.mosq);
    const auto now = Clock::now();
    c.Housekeeping(now);
    if (stop_ && stop_by == Clock::time_point{}) stop_by = now + std::chrono::seconds(1);
    const bool drained = c.queue->records() == 0 || c.state != Conn::State::kConnected;
    if (stop_ && (drained || now >= stop_by)) break;
  }
  if (c.state == Conn::State::kConnected) {  // a clean stop: the will is not sent
    int mid = 0;
    if (c.Send(c.Topic("online"), c.OnlineJson(false), true, &mid)) {
      mosquitto_loop_write(c.mosq, 1);
    }
    mosquitto_disconnect(c.mosq);
  }
  connected_ = false;
  if (Status s = c.queue->Sync(); !s) spdlog::warn("mqtt: {}", s.error());
}

}  // namespace tensorcal::daemon
