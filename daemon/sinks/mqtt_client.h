// The MQTT sink's inside, shared by its files: the topics of each class and the
// sink thread's client state (MqttSink::Conn: the libmosquitto client, the disk
// queue, the messages in flight), which only the sink's thread touches.
// Not for use outside daemon/sinks/mqtt_*.cc.
#pragma once

#include <mosquitto.h>

#include <chrono>
#include <cstdint>
#include <deque>
#include <memory>
#include <string>

#include "daemon/error_throttle.h"
#include "daemon/sinks/disk_queue.h"
#include "daemon/sinks/mqtt_sink.h"
#include "formats/stream_json.h"

namespace tensorcal::daemon::mqtt {

using Clock = std::chrono::steady_clock;

// The topic level of a class, or nullptr for classes that are not published.
inline const char* TopicOf(LineClass c) {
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

inline bool Retained(LineClass c) {
  return c == LineClass::kStatus || c == LineClass::kSession ||
         c == LineClass::kCalibration;
}

inline int64_t UtcNowNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

}  // namespace tensorcal::daemon::mqtt

namespace tensorcal::daemon {

using mqtt::Clock;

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
    if (online) j += R"(,"time":")" + formats::IsoTime(mqtt::UtcNowNs()) + "\"";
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

}  // namespace tensorcal::daemon
