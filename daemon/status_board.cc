// StatusBoard: what STATUS says, behind one lock.
#include "daemon/status_board.h"

#include <algorithm>

namespace tensorcal::daemon {

const char* CounterName(Counter c) {
  static constexpr const char* kNames[] = {
      "frames",      "blocks",          "gaps",        "queue_drops",  "tensors", "tmi",
      "tmi_garbage", "tmi_low_quality", "adc_unplugs", "device_errors"};
  static_assert(std::size(kNames) == static_cast<size_t>(Counter::kCount));
  return kNames[static_cast<size_t>(c)];
}

rig::PartState* StatusBoard::Device(const std::string& key) {
  for (rig::PartState& d : devices_)
    if (d.key == key) return &d;
  devices_.push_back({.key = key, .state = "ok"});
  return &devices_.back();
}

void StatusBoard::SetDevice(const std::string& key, const std::string& name) {
  std::lock_guard<std::mutex> l(mu_);
  Device(key)->name = name;
}

void StatusBoard::DeviceState(const std::string& key, const std::string& state) {
  std::lock_guard<std::mutex> l(mu_);
  Device(key)->state = state;
}

void StatusBoard::DeviceError(const std::string& key, const std::string& why) {
  std::lock_guard<std::mutex> l(mu_);
  rig::PartState* d = Device(key);
  d->state = "error: " + why;
  d->last_error = why;
}

void StatusBoard::Watch(const Sink* sink) {
  std::lock_guard<std::mutex> l(mu_);
  sinks_.push_back(sink);
}

void StatusBoard::Unwatch(const Sink* sink) {
  std::lock_guard<std::mutex> l(mu_);
  sinks_.erase(std::remove(sinks_.begin(), sinks_.end(), sink), sinks_.end());
}

namespace {

rig::PartState OutputState(std::string key, const SinkHealth& h) {
  return {.key = std::move(key),
          .state = h.ok ? "ok" : "failing: " + h.why,
          .dropped = h.dropped};
}

}  // namespace

void StatusBoard::SetOutput(const std::string& key, const SinkHealth& h) {
  std::lock_guard<std::mutex> l(mu_);
  auto it = std::find_if(outputs_.begin(), outputs_.end(),
                         [&](const rig::PartState& o) { return o.key == key; });
  if (it == outputs_.end()) it = outputs_.insert(it, {.key = key});
  *it = OutputState(key, h);
}

void StatusBoard::SetSession(const std::string& state) {
  std::lock_guard<std::mutex> l(mu_);
  session_ = state;
}

void StatusBoard::SetCalibration(const std::string& id) {
  std::lock_guard<std::mutex> l(mu_);
  calibration_ = id;
}

void StatusBoard::SetTemperature(const rig::TemperatureReport& t) {
  std::lock_guard<std::mutex> l(mu_);
  temperature_ = t;
}

void StatusBoard::SetTargets(const rig::TargetsReport& t) {
  std::lock_guard<std::mutex> l(mu_);
  targets_ = t;
}

void StatusBoard::SetGnss(const rig::GnssReport& g) {
  std::lock_guard<std::mutex> l(mu_);
  gnss_ = g;
}

void StatusBoard::SetClock(const rig::ClockReport& c) {
  std::lock_guard<std::mutex> l(mu_);
  clock_ = c;
}

void StatusBoard::Add(Counter c, uint64_t n) {
  std::lock_guard<std::mutex> l(mu_);
  counters_[static_cast<size_t>(c)] += n;
}

void StatusBoard::Set(Counter c, uint64_t v) {
  std::lock_guard<std::mutex> l(mu_);
  counters_[static_cast<size_t>(c)] = v;
}

uint64_t StatusBoard::Get(Counter c) const {
  std::lock_guard<std::mutex> l(mu_);
  return counters_[static_cast<size_t>(c)];
}

rig::StatusReport StatusBoard::Report() const {
  std::lock_guard<std::mutex> l(mu_);
  rig::StatusReport r;
  r.session = session_;
  r.calibration = calibration_;
  r.devices = devices_;
  r.temperature = temperature_;
  r.gnss = gnss_;
  r.targets = targets_;
  r.clock = clock_;
  uint64_t stream_dropped = 0;
  for (const Sink* s : sinks_) {
    const SinkHealth h = s->Health();
    r.outputs.push_back(OutputState(std::string(s->name()), h));
    if (s->name() == "stream") stream_dropped = h.dropped;
  }
  r.outputs.insert(r.outputs.end(), outputs_.begin(), outputs_.end());
  for (size_t c = 0; c < counters_.size(); ++c)
    r.counters.emplace_back(CounterName(static_cast<Counter>(c)), counters_[c]);
  r.counters.emplace_back("stream_dropped", stream_dropped);
  return r;
}

}  // namespace tensorcal::daemon
