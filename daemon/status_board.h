// StatusBoard: what STATUS says, in one place behind one lock: every device with
// its backend, state and last error, every output's Health(), the session, the
// calibration in force, and the counters.
//
//   StatusBoard board;
//   board.SetDevice("adc", "adc sim");
//   board.DeviceError("adc", "adc sim: unplugged");   // state and last error
//   board.Add(Counter::kFrames, 156);
//   board.SetOutput("capture", capture.Health());     // "failing: <why>" in STATUS
//   std::string members = board.Members();            // the daemon's STATUS members
//
// Threading: any thread. Acquisition threads count into it once per block or
// reading (never per frame), the stream server reads it for STATUS. Outputs are
// lent (Watch) and must outlive the board's last Report(): the daemon declares
// the board before the outputs, so they are destroyed first — and Unwatch'ed.
#pragma once

#include <array>
#include <cstdint>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "daemon/sink.h"
#include "rig/lines.h"

namespace tensorcal::daemon {

enum class Counter {
  kFrames,
  kBlocks,
  kGaps,
  kQueueDrops,
  kTensors,
  kTmi,
  kTmiGarbage,
  kTmiLowQuality,
  kAdcUnplugs,
  kDeviceErrors,
  kCount,  // not a counter: how many there are
};
// The counter's name in STATUS.
const char* CounterName(Counter c);

class StatusBoard {
 public:
  // A device appears with state "ok"; setting it again renames the backend.
  void SetDevice(const std::string& key, const std::string& name);
  void DeviceState(const std::string& key, const std::string& state);
  // state "error: WHY", and WHY kept as last_error after it recovers.
  void DeviceError(const std::string& key, const std::string& why);
  void Watch(const Sink* sink);
  void Unwatch(const Sink* sink);
  // An output that is not a Sink (the capture) reports its health here.
  void SetOutput(const std::string& key, const SinkHealth& h);
  void SetSession(const std::string& state);
  void SetCalibration(const std::string& id);
  // The heads' temperatures (the processing loop, once per block).
  void SetTemperature(const rig::TemperatureReport& t);
  // The receiver and the system clock (the processing loop, a few times a second).
  void SetGnss(const rig::GnssReport& g);
  void SetClock(const rig::ClockReport& c);
  // The live target chain (its own thread, after each block it takes).
  void SetTargets(const rig::TargetsReport& t);
  void Add(Counter c, uint64_t n = 1);
  void Set(Counter c, uint64_t v);
  uint64_t Get(Counter c) const;
  rig::StatusReport Report() const;
  std::string Members() const { return rig::StatusMembers(Report()); }

 private:
  rig::PartState* Device(const std::string& key);  // under mu_
  mutable std::mutex mu_;
  std::vector<rig::PartState> devices_;
  std::vector<const Sink*> sinks_;
  std::vector<rig::PartState> outputs_;  // SetOutput's
  std::string session_ = "idle", calibration_;
  std::optional<rig::TemperatureReport> temperature_;
  std::optional<rig::GnssReport> gnss_;
  std::optional<rig::ClockReport> clock_;
  std::optional<rig::TargetsReport> targets_;
  std::array<uint64_t, static_cast<size_t>(Counter::kCount)> counters_{};
};

}  // namespace tensorcal::daemon
