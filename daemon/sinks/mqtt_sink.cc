// The MQTT output: a bounded hand-off from Publish() to the sink's thread, which
// writes the lines to the disk queue and drives the client (mqtt_client.cc).
#include <poll.h>
#include <spdlog/spdlog.h>
#include <sys/eventfd.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <thread>

#include "daemon/sinks/mqtt_client.h"

namespace tensorcal::daemon {
namespace {

// mosquitto_lib_init once per process, before the first client.
void InitLibrary() {
  static const int rc = mosquitto_lib_init();
  if (rc != MOSQ_ERR_SUCCESS) spdlog::error("mqtt: {}", mosquitto_strerror(rc));
}

// The queue under [daemon] state_dir: what the keys do not say.
MqttOptions InTheStateDir(const MqttOptions& o, const SinkContext& c) {
  MqttOptions out = o;
  out.state_dir = c.state_dir;
  return out;
}

Result<std::unique_ptr<Sink>> OpenMqtt(const MqttOptions& options, const SinkContext& c) {
  const MqttOptions o = InTheStateDir(options, c);
  auto sink = MqttSink::Start(o);
  if (!sink) return Error(sink.error());
  spdlog::info("mqtt: publishing to {} as {}", o.broker, o.rig_id);
  return std::unique_ptr<Sink>(std::move(*sink));
}

std::string CheckMqtt(const MqttOptions& options, const SinkContext& c) {
  std::string why;
  return InTheStateDir(options, c).IsValid(&why) ? std::string() : why;
}

}  // namespace

SinkRow MqttSinkRow() {
  return SinkRowOf<MqttOptions>({
      .name = "mqtt",
      .section = "mqtt",
      .keys = MqttKeys,
      .enabled = [](const MqttOptions& o) { return o.enabled; },
      .open = OpenMqtt,
      .check = CheckMqtt,
      .check_key = "mqtt.broker",
  });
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
    if (const char* level = mqtt::TopicOf(static_cast<LineClass>(k))) {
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
      if (!mqtt::TopicOf(line.cls)) continue;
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
