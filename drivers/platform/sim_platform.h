// A simulated rotation platform: a real Modbus server (libmodbus), TCP or RTU,
// with rate-limited axes, settling, and fault injection. Runs in a thread for
// tests, or standalone as `tensorcal sim-platform`.
//
//   SimPlatformOptions o;                        // tcp://127.0.0.1:0 picks a port
//   auto sim = SimPlatform::Create(o);
//   (*sim)->Start();
//   OpenModbusPlatform({.endpoint = "tcp://127.0.0.1:" +
//   std::to_string((*sim)->port())});
#pragma once

#include <atomic>
#include <chrono>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "common/result.h"
#include "drivers/platform/registers.h"

namespace tensorcal::drivers::platform {

struct SimPlatformOptions {
  // "tcp://HOST:PORT" (port 0: any free port) or "rtu:/dev/ttyX".
  std::string listen = "tcp://127.0.0.1:0";
  int baud = 19200;
  char parity = 'N';
  int data_bits = 8;
  int stop_bits = 1;
  RegisterMap map;
  double rate_deg_s = 90;  // each axis turns at most this fast
  double settle_s = 0.1;   // after arriving, before "in position"
  Vec3 start_deg = Vec3::Zero();
  // Fault injection: stop answering this long after Start (< 0: never).
  double silent_after_s = -1;
  // … and answer again this long after that (< 0: never): an outage that ends.
  double silent_for_s = -1;

  bool IsValid(std::string* error) const;
};

class SimPlatform {
 public:
  static Result<std::unique_ptr<SimPlatform>> Create(const SimPlatformOptions& options);
  ~SimPlatform();
  void Start();
  void Stop();
  int port() const { return port_; }  // TCP: the port it listens on

  // Fault injection; safe from any thread.
  void SetSilent(bool silent) { silent_ = silent; }   // stop answering
  void SetException(int code) { exception_ = code; }  // reply with this exception
  void SetFault(uint16_t code);                       // fault bit + code (0 clears)
  Vec3 attitude() const;
  uint64_t requests() const { return requests_.load(); }

 private:
  explicit SimPlatform(SimPlatformOptions o) : o_(std::move(o)) {}
  void Run();
  void Step(std::chrono::steady_clock::time_point now);  // motion, under mu_
  void Handle(const uint8_t* query, int length);

  SimPlatformOptions o_;
  void* ctx_ = nullptr;      // modbus_t*
  void* mapping_ = nullptr;  // modbus_mapping_t*
  int listen_fd_ = -1;
  int port_ = 0;
  std::vector<int> clients_;
  std::thread thread_;
  std::atomic<bool> stop_{false}, silent_{false};
  std::atomic<int> exception_{0};
  std::atomic<uint64_t> requests_{0};

  mutable std::mutex mu_;  // guards the motion state below
  PlatformState state_;
  Vec3 target_ = Vec3::Zero();
  bool homing_ = false;
  std::chrono::steady_clock::time_point last_, arrived_, started_;
};

}  // namespace tensorcal::drivers::platform
