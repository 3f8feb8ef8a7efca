// The MQTT sink's client: connecting, losing the connection, sending from the
// disk queue and retiring what the broker acknowledged (the sink's thread).
#include "daemon/sinks/mqtt_client.h"

#include <poll.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cerrno>
#include <cstring>

namespace tensorcal::daemon {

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
                                             mqtt::Retained(static_cast<LineClass>(k)))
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
                        R"(","time":")" + formats::IsoTime(mqtt::UtcNowNs()) +
                        R"(","lines":)" + std::to_string(total - announced) +
                        R"(,"total":)" + std::to_string(total) + "}";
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

}  // namespace tensorcal::daemon
