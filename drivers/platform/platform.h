// The rotation platform: one small interface, a Modbus (TCP or RTU) backend, and a
// simulated platform that is a real Modbus server (docs/protocols.md#rotation-platform).
//
//   PlatformOptions o;
//   o.endpoint = "tcp://192.168.1.20:502";   // or "rtu:/dev/ttyUSB1"
//   Result<std::unique_ptr<Platform>> p = OpenModbusPlatform(o);
//   Status s = (*p)->MoveTo({30, -20, 90});   // degrees
//   Result<PlatformState> st = (*p)->WaitInPosition(20000);
//
// Every error names the platform's endpoint and the register it was about.
// Threading: a Platform belongs to the thread that calls it.
#pragma once

#include <memory>
#include <string>

#include "common/result.h"
#include "drivers/platform/registers.h"

namespace tensorcal::drivers::platform {

struct PlatformOptions {
  // "tcp://HOST:PORT" or "rtu:/dev/ttyX".
  std::string endpoint = "tcp://127.0.0.1:1502";
  // RTU line settings.
  int baud = 19200;
  char parity = 'N';
  int data_bits = 8;
  int stop_bits = 1;
  RegisterMap map;
  // Time to wait for one reply.
  int response_timeout_ms = 500;
  // Extra tries of an operation after a timeout or lost connection, waiting
  // backoff_ms, then twice that, … between them. Exception replies are not retried.
  int retries = 3;
  int backoff_ms = 100;
  // How close the actual angles must be to the target to count as arrived.
  double tolerance_deg = 0.05;
  // Polling interval while waiting for "in position".
  int poll_ms = 50;

  bool IsValid(std::string* error) const;
};

class Platform {
 public:
  virtual ~Platform() = default;
  // Writes the target and the move command.
  virtual Status MoveTo(const Vec3& attitude_deg) = 0;
  virtual Status Stop() = 0;
  virtual Status Home() = 0;
  virtual Result<PlatformState> Read() = 0;
  // Polls until "in position" at the last target, a fault, or the timeout.
  virtual Result<PlatformState> WaitInPosition(int timeout_ms) = 0;
  virtual std::string name() const = 0;
};

Result<std::unique_ptr<Platform>> OpenModbusPlatform(const PlatformOptions& options);

}  // namespace tensorcal::drivers::platform
