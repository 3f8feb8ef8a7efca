// The MQTT output of tensorcald: every stream line on tensorcal/<rig_id>/<class>,
// stored on disk and forwarded in order while the broker is away
// (docs/daemon.md#the-mqtt-output).
//
//   MqttOptions o;
//   o.broker = "mqtts://camp.example:8883";
//   o.rig_id = "rig-3";
//   o.state_dir = "/var/lib/tensorcal";       // the queue: STATE_DIR/mqtt-queue/
//   o.ca_file = "/etc/tensorcal/camp-ca.pem";
//   o.credentials_file = "/etc/tensorcal/mqtt.cred";   // "user:password", mode 0600
//   auto sink = MqttSink::Start(o);           // an error names the file or key
//   (*sink)->Publish(lines);                  // never blocks
//
// Topics, each carrying the stream's JSON object of that class (docs/stream.md):
//   tensor       TENSOR, decimated to tensor_rate_hz          QoS 1
//   tmi          TMI                                          QoS 1
//   status       STATUS                                       QoS 1, retained
//   session      SESSION                                      QoS 1, retained
//   calibration  CALIBRATION                                  QoS 1, retained
//   online       {"class":"ONLINE","online":true|false,...}   QoS 1, retained;
//                false is the last will, sent by the broker when the rig is lost
//   dropped      {"class":"DROPPED","lines":N,...}            QoS 1, after lines
//                were lost (queue full), once the broker is reachable again
// Other classes (VERSION, PLATFORM, ERROR, the stream's own DROPPED) stay local.
//
// Path of a line: Publish() (processing thread) copies it into a bounded
// in-memory queue (a full one drops and counts) → the sink's thread appends it to
// the disk queue (daemon/sinks/disk_queue.h) → publishes it from there at QoS 1
// and acknowledges it in the queue when the broker's PUBACK arrives. So every
// line is in the queue's file before it is sent, survives a restart, and is sent
// in order with its own `time`.
//
// Batching (the cost at 1 kHz): the thread works in rounds. A round writes all
// lines handed over since the last one with one write(2), sends them, and reads
// every PUBACK that has arrived. While the thread is caught up (nothing left to
// send) a round starts at most every 50 ms, so at 1 kHz a round handles ~50
// lines and their PUBACKs instead of waking once per PUBACK (subscribers see
// lines up to 50 ms later); while it drains a backlog it does not wait. What a
// crash of the daemon (SIGKILL, abort) loses: the lines handed over but not yet
// written, at most one round (≤ 50 ms and one round's work). A power cut loses
// also what was written but not yet fsync'd (≤ 1 s). Lines written but not
// acknowledged are sent again after a restart (at least once). The common
// mistake: reading Health().ok as "connected"; it is false while the broker is
// unreachable, with the reason and the backlog.
//
// Threading: the sink's own thread owns the libmosquitto client (driven by its
// own poll loop, so a TLS or authentication failure is retried with a capped
// backoff instead of ending a library thread) and the disk queue. Publish() and
// Health() may be called from any thread.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <mutex>
#include <span>
#include <string>
#include <thread>
#include <vector>

#include "common/result.h"
#include "daemon/sink.h"
#include "daemon/sink_table.h"
#include "formats/key_table.h"

namespace tensorcal::daemon {

struct MqttOptions {
  bool enabled = false;  // [mqtt] enabled: publish to the broker at all
  // mqtt://HOST:PORT, or mqtts://HOST:PORT for TLS (port defaults 1883 / 8883).
  // mqtt:// to a host that is not loopback is refused unless allow_plaintext.
  std::string broker = "mqtt://127.0.0.1:1883";
  std::string rig_id = "rig";  // the topic level: tensorcal/<rig_id>/...; [A-Za-z0-9_.-]
  double tensor_rate_hz = 10;  // TENSOR lines published per second (0: every one)
  double queue_mb = 64;        // the disk queue's bound; the oldest is dropped beyond
  std::string ca_file;    // PEM CA for mqtts:// ("" : the system's CAs in /etc/ssl/certs)
  std::string cert_file;  // client certificate (PEM), with key_file; optional
  std::string key_file;   // client key (PEM, unencrypted)
  // A file with one line "user:password", readable by the daemon's user only
  // (mode 0600 or 0400); "" : no authentication.
  std::string credentials_file;
  bool allow_plaintext = false;  // allow mqtt:// to a host that is not loopback
  // The members below are no key of [mqtt] (MqttKeys): the daemon runs with
  // these values; tests and benches set them.
  int keepalive_s = 30;  // MQTT keepalive; a dead link is noticed in 1.5×
  // The queue: STATE_DIR/mqtt-queue/ (the daemon's row sets [daemon] state_dir).
  std::string state_dir = "/var/lib/tensorcal";
  double reconnect_min_s = 1;   // first retry delay; doubles per failure ...
  double reconnect_max_s = 60;  // ... up to this
  size_t memory_lines = 65536;  // lines held between Publish() and the disk queue
  int max_inflight = 1000;      // messages sent but not yet acknowledged by the broker
  bool IsValid(std::string* error) const;
};

// The broker address, split. Hosts: a name, an IPv4 address or [IPv6].
struct BrokerAddress {
  bool tls = false;
  std::string host;
  int port = 0;
  bool loopback() const;
};
Result<BrokerAddress> ParseBroker(const std::string& url);

// The keys of [mqtt], each prefix + its member's name, with MqttOptions'
// defaults: the one reader of the section (its problems "file:line: mqtt.key: …").
std::vector<formats::Key<MqttOptions>> MqttKeys(const std::string& prefix);
// Its row of the output table (daemon/sink_table.h): "mqtt", in [mqtt]; the
// config check reports IsValid's problem at mqtt.broker.
SinkRow MqttSinkRow();

// "user:password" from the first line of `path`, refused when group or others
// may read the file (the message says how to fix it).
Status ReadMqttCredentials(const std::string& path, std::string* user,
                           std::string* password);

class MqttSink final : public Sink {
 public:
  // Checks the options, reads the credentials file (refused when group or others
  // may read it), opens the disk queue and starts the thread. The broker need not
  // be reachable.
  static Result<std::unique_ptr<MqttSink>> Start(const MqttOptions& options);
  ~MqttSink() override;  // sends what it can for up to 1 s, then keeps the rest on disk

  std::string_view name() const override { return "mqtt"; }
  void Publish(std::span<const Line> lines) override;
  SinkHealth Health() const override;

  bool connected() const { return connected_.load(); }
  uint64_t queued() const { return queued_.load(); }  // on disk, not yet acknowledged
  uint64_t sent() const { return acked_.load(); }     // acknowledged by the broker

 private:
  // Lines handed from Publish() to the sink's thread, as disk-queue records
  // (class byte + JSON) end to end; two of them are swapped, so their capacity
  // is reused and a line costs no allocation.
  struct Batch {
    std::string bytes;
    std::vector<size_t> ends;  // where each record ends in `bytes`
  };
  struct Conn;  // the sink thread's state (libmosquitto client, disk queue)
  explicit MqttSink(MqttOptions o);
  void Run();
  void SetFailure(std::string why);

  MqttOptions o_;
  std::string user_, password_;
  std::unique_ptr<Conn> conn_;  // used by the sink's thread only
  int wake_fd_ = -1;

  std::mutex mu_;  // guards pending_ and next_tensor_ns_
  Batch pending_;
  int64_t next_tensor_ns_ = 0;

  mutable std::mutex health_mu_;  // guards why_
  std::string why_;               // "" : ok
  std::atomic<bool> connected_{false}, stop_{false};
  std::atomic<uint64_t> memory_dropped_{0}, disk_dropped_{0}, queued_{0}, acked_{0};
  std::thread thread_;
};

}  // namespace tensorcal::daemon
