// The backends of each device kind, by name.
#include "drivers/registry.h"

#include <array>

namespace tensorcal::drivers {
namespace {

#ifndef TENSORCAL_HAVE_LIBUSB
#define TENSORCAL_HAVE_LIBUSB 0
#endif
#ifndef TENSORCAL_HAVE_LIBMODBUS
#define TENSORCAL_HAVE_LIBMODBUS 0
#endif

// One line per backend: a new backend is one more line here and its folder.
constexpr std::array<Backend, 10> kBackends = {{
    {Kind::kAdc, "usb", TENSORCAL_HAVE_LIBUSB, "the USB2852-class card over libusb",
     "libusb-1.0"},
    {Kind::kAdc, "sim", true, "a simulated card driven by the physics model", ""},
    {Kind::kAdc, "replay", true, "a capture played back", ""},
    {Kind::kPlatform, "modbus", TENSORCAL_HAVE_LIBMODBUS,
     "a rotation platform over Modbus TCP or RTU", "libmodbus"},
    {Kind::kPlatform, "sim", TENSORCAL_HAVE_LIBMODBUS,
     "a simulated platform (a Modbus server)", "libmodbus"},
    {Kind::kPlatform, "manual", true, "a cross turned by hand: postures by stillness",
     ""},
    {Kind::kPlatform, "replay", true, "a capture played back", ""},
    {Kind::kTmi, "serial", true, "a proton/Overhauser magnetometer on a serial port", ""},
    {Kind::kTmi, "modbus", TENSORCAL_HAVE_LIBMODBUS,
     "a magnetometer with a Modbus interface", "libmodbus"},
    {Kind::kTmi, "sim", true, "a simulated magnetometer writing into a pty", ""},
}};

}  // namespace

std::string_view KindName(Kind k) {
  switch (k) {
    case Kind::kAdc:
      return "adc";
    case Kind::kPlatform:
      return "platform";
    case Kind::kTmi:
      return "tmi";
  }
  return "?";
}

std::span<const Backend> Backends() { return kBackends; }

Status CheckBackend(Kind kind, std::string_view name) {
  std::string known;
  for (const Backend& b : kBackends) {
    if (b.kind != kind) continue;
    if (b.name == name) {
      if (b.built) return Status::Ok();
      return Error("driver " + std::string(name) + " for the " +
                   std::string(KindName(kind)) + " is not compiled in (needs " +
                   std::string(b.needs) + ")");
    }
    known += (known.empty() ? "" : ", ") + std::string(b.name);
  }
  // A replayed tmi is part of the capture replay, named "replay" too.
  if (kind == Kind::kTmi && name == "replay") return Status::Ok();
  return Error("unknown driver '" + std::string(name) + "' for the " +
               std::string(KindName(kind)) + " (known: " + known +
               (kind == Kind::kTmi ? ", replay" : "") + ")");
}

}  // namespace tensorcal::drivers
