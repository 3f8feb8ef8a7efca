// A template for a new device kind: copy this folder, rename, fill the slots.
//
// A device kind is one folder under drivers/ and one line per backend in
// drivers/registry.cc. Every file a new kind touches:
//   drivers/<kind>/<kind>.h        the interface below, its options and records
//   drivers/<kind>/<real>.cc       the real backend (Open… factory)
//   drivers/<kind>/sim_<kind>.cc   a simulated backend: a real protocol peer
//                                  (a pty, a Modbus server, a USB emulation)
//   drivers/registry.cc            one line per backend; stubs.cc when its
//                                  library may be missing at build time
//   capture/capture.h, replay.cc   a record type and a replay backend
//   tests/<kind>_test.cc           through the real library path
//   fuzz/<kind>_fuzz.cc            for every parser of what the device sends
//   docs/drivers.md                a section: protocol, options, errors
//
// The slots, in the shape every kind here has (see tmi/tmi.h for a real one):
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "common/result.h"
#include "drivers/clock.h"

namespace tensorcal::drivers::thermometer {

// What one reading is: a value, and when it arrived (monotonic and UTC).
struct Reading {
  double celsius = 0;
  Timestamp at;
};

// Counters the operator tools and the daemon's STATUS show.
struct Counters {
  uint64_t readings = 0;
  uint64_t garbage = 0;  // what arrived but was not a reading
};

// Options: every field has a default and a comment; IsValid names the field.
struct Options {
  std::string device = "/dev/ttyUSB2";  // where the real device is
  double rate_hz = 1;                   // how often it reports
  bool IsValid(std::string* error) const {
    if (device.empty() || !(rate_hz > 0)) {
      *error = device.empty() ? "device is empty" : "rate_hz must be > 0";
      return false;
    }
    return true;
  }
};

// The interface: small, and errors are values that name the device.
class Source {
 public:
  virtual ~Source() = default;
  // Waits up to timeout_ms; appends what arrived. Never blocks longer.
  virtual Status Poll(int timeout_ms, std::vector<Reading>* out) = 0;
  virtual const Counters& counters() const = 0;
  // "thermometer serial:/dev/ttyUSB2": every error starts with it.
  virtual std::string name() const = 0;
};

// The factory opens the device at once, so a missing one is reported by name.
Result<std::unique_ptr<Source>> OpenSerialThermometer(const Options& options);

}  // namespace tensorcal::drivers::thermometer
