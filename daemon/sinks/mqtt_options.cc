// The MQTT output's options: the broker address, their check and their keys.
#include <cstdlib>
#include <limits>

#include "daemon/sinks/mqtt_sink.h"

namespace tensorcal::daemon {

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

std::vector<formats::Key<MqttOptions>> MqttKeys(const std::string& prefix) {
  using O = MqttOptions;
  using formats::Boolean;
  using formats::Number;
  using formats::Text;
  const O d;
  const formats::KeyRange positive{0, std::numeric_limits<double>::infinity(), true};
  const formats::KeyRange non_negative{0, std::numeric_limits<double>::infinity(), false};
  return {
      Boolean<O>(
          prefix + "enabled", [](auto& o) -> auto& { return o.enabled; }, d.enabled,
          "publish to an MQTT broker"),
      Text<O>(
          prefix + "broker", [](auto& o) -> auto& { return o.broker; }, d.broker, {},
          "mqtt://HOST:PORT, or mqtts://HOST:PORT for TLS"),
      Text<O>(
          prefix + "rig_id", [](auto& o) -> auto& { return o.rig_id; }, d.rig_id, {},
          "topics tensorcal/<rig_id>/..."),
      Number<O>(
          prefix + "tensor_rate_hz", [](auto& o) -> auto& { return o.tensor_rate_hz; },
          d.tensor_rate_hz, non_negative, "TENSOR lines published per second (0: all)"),
      Number<O>(
          prefix + "queue_mb", [](auto& o) -> auto& { return o.queue_mb; }, d.queue_mb,
          positive, "disk queue while the broker is away; the oldest dropped beyond"),
      Text<O>(
          prefix + "ca_file", [](auto& o) -> auto& { return o.ca_file; }, d.ca_file, {},
          "PEM CA for mqtts:// (\"\": the system's)"),
      Text<O>(
          prefix + "cert_file", [](auto& o) -> auto& { return o.cert_file; }, d.cert_file,
          {}, "client certificate (PEM), with key_file"),
      Text<O>(
          prefix + "key_file", [](auto& o) -> auto& { return o.key_file; }, d.key_file,
          {}, "client key (PEM)"),
      Text<O>(
          prefix + "credentials_file",
          [](auto& o) -> auto& { return o.credentials_file; }, d.credentials_file, {},
          "a line user:password, readable only by the daemon's user"),
      Boolean<O>(
          prefix + "allow_plaintext", [](auto& o) -> auto& { return o.allow_plaintext; },
          d.allow_plaintext, "allow mqtt:// to a host that is not loopback"),
  };
}

}  // namespace tensorcal::daemon
