// A template for a new backend or a new device kind: copy, rename, fill the slots.
//
// A new backend of an existing kind (a second ADC card, say) touches:
//   drivers/<kind>/<backend>.cc   the backend: a class behind the kind's interface
//                                 and its Open… function (options in <kind>.h or
//                                 a <backend>.h beside it)
//   drivers/registry.cc           one row: name, what, needs, open; its source in
//                                 drivers/CMakeLists.txt (under an if() when a
//                                 library may be missing: the row's open is then
//                                 If(kHaveIt, …), null, and says "not compiled in")
//   tests/<kind>_test.cc          the backend through Open<Kind::k…>("<backend>")
// Nothing else: the daemon (daemon/device_set.cc), `tensorcal adc|platform|tmi`
// and `--check-config` reach it by its name through the table, and the test
// Drivers.EveryBackendOpensThroughTheRegistry fails if one of them starts
// opening a backend by itself.
//
// A new device kind (below, a thermometer) touches in addition:
//   drivers/<kind>/<kind>.h        the interface below, its options and records
//   drivers/registry.h             one Kind value, its KindOf<> (device, settings,
//                                  name) and the kind in EveryKind
//   drivers/registry.cc            its table and Backends<> specialisation
//   drivers/<kind>/sim_<kind>.cc   a simulated backend: a real protocol peer
//                                  (a pty, a Modbus server, a USB emulation)
//   capture/ and the daemon        a record type, its replay, a config section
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
