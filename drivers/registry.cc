// The backends of each device kind, by name, with the functions that open them.
#include "drivers/registry.h"

#include <array>

#include "drivers/tmi/line_parser.h"

namespace tensorcal::drivers {
namespace {

#ifndef TENSORCAL_HAVE_LIBUSB
#define TENSORCAL_HAVE_LIBUSB 0
#endif
#ifndef TENSORCAL_HAVE_LIBMODBUS
#define TENSORCAL_HAVE_LIBMODBUS 0
#endif
#ifndef TENSORCAL_HAVE_LIBGPS
#define TENSORCAL_HAVE_LIBGPS 0
#endif
constexpr bool kUsb = TENSORCAL_HAVE_LIBUSB;
constexpr bool kGps = TENSORCAL_HAVE_LIBGPS;
constexpr bool kModbus = TENSORCAL_HAVE_LIBMODBUS;

// The open function when the backend is built, null when it is compiled out.
template <typename F>
constexpr F* If(bool built, F* open) {
  return built ? open : nullptr;
}

template <Kind K>
Result<std::unique_ptr<DeviceOf<K>>> NoCapture() {
  return Error("driver replay for the " + std::string(KindName(K)) +
               " needs the capture file to play (adc.capture)");
}

// ---- adc
Result<std::unique_ptr<adc::AdcDevice>> OpenUsb(const AdcSettings& s) {
  return adc::OpenUsbAdc(s.adc);
}
Result<std::unique_ptr<adc::AdcDevice>> OpenSimAdc(const AdcSettings& s) {
  adc::SimAdcOptions o = s.sim;
  o.adc = s.adc;
  return adc::MakeSimAdc(o);
}
Result<std::unique_ptr<adc::AdcDevice>> OpenReplayAdc(const AdcSettings& s) {
  if (!s.playback) return NoCapture<Kind::kAdc>();
  return s.playback->ReplayAdc(s.real_time);
}

// The checks of the rows' own options: a problem names the key it is at.
std::vector<SettingsProblem> Problem(std::string key, bool ok, const std::string& why) {
  if (ok) return {};
  return {{std::move(key), why}};
}
std::vector<SettingsProblem> CheckModbusPlatform(const PlatformSettings& s) {
  std::string why;
  return Problem("endpoint", s.platform.IsValid(&why), why);
}
std::vector<SettingsProblem> CheckSimPlatform(const PlatformSettings& s) {
  return Problem("endpoint", s.platform.endpoint.rfind("tcp://", 0) == 0,
                 "the simulated platform listens on tcp://ADDRESS:PORT");
}
// The backends that read lines take the parser's options.
std::vector<SettingsProblem> CheckParser(const TmiSettings& s) {
  auto parser = tmi::LineParser::Create(s.serial.parser);
  if (parser) return {};
  return {{"regex", parser.error()}};
}
std::vector<SettingsProblem> CheckSerial(const TmiSettings& s) {
  std::string why;
  std::vector<SettingsProblem> out = Problem("device", s.serial.IsValid(&why), why);
  for (SettingsProblem& p : CheckParser(s)) out.push_back(std::move(p));
  return out;
}
std::vector<SettingsProblem> CheckModbusTmi(const TmiSettings& s) {
  std::string why;
  return Problem("endpoint", s.modbus.IsValid(&why), why);
}
std::vector<SettingsProblem> CheckSimGnss(const GnssSettings& s) {
  std::string why;
  return Problem("sim_speed_m_s", s.sim.IsValid(&why), why);
}

// One row per backend: a new backend is one more row here and its own file.
const std::array<Backend<Kind::kAdc>, 3> kAdc = {{
    {"usb", "the USB2852-class card over libusb", "libusb-1.0", If(kUsb, OpenUsb)},
    {"sim", "a simulated card driven by the physics model", "", OpenSimAdc, nullptr,
     false, true},
    {"replay", "a capture played back", "", OpenReplayAdc, nullptr, true},
}};

// ---- platform
Result<std::unique_ptr<platform::Platform>> OpenModbus(const PlatformSettings& s) {
  return platform::OpenModbusPlatform(s.platform);
}
Result<std::unique_ptr<platform::Platform>> OpenManual(const PlatformSettings& s) {
  if (!s.stillness) return Error("platform manual: needs the field's stillness");
  return platform::MakeManualPlatform(s.stillness, s.say);
}
Result<std::unique_ptr<platform::Platform>> OpenReplayPlatform(
    const PlatformSettings& s) {
  if (!s.playback) return NoCapture<Kind::kPlatform>();
  return s.playback->ReplayPlatform();
}

const std::array<Backend<Kind::kPlatform>, 4> kPlatform = {{
    {"modbus", "a rotation platform over Modbus TCP or RTU", "libmodbus",
     If(kModbus, OpenModbus), CheckModbusPlatform},
    {"sim", "a simulated platform (a Modbus server)", "libmodbus",
     If(kModbus, OpenModbus), CheckSimPlatform, false, true},
    {"manual", "a cross turned by hand: postures by stillness", "", OpenManual},
    {"replay", "a capture played back", "", OpenReplayPlatform, nullptr, true},
}};

// ---- tmi
Result<std::unique_ptr<tmi::TmiSource>> OpenSerial(const TmiSettings& s) {
  return tmi::OpenSerialTmi(s.serial);
}
Result<std::unique_ptr<tmi::TmiSource>> OpenModbusTmi(const TmiSettings& s) {
  return tmi::OpenModbusTmi(s.modbus);
}
Result<std::unique_ptr<tmi::TmiSource>> OpenSimTmi(const TmiSettings& s) {
  return tmi::OpenSimTmi(s.sim, s.serial);
}
Result<std::unique_ptr<tmi::TmiSource>> OpenReplayTmi(const TmiSettings& s) {
  if (!s.playback) return NoCapture<Kind::kTmi>();
  return s.playback->ReplayTmi(s.real_time, s.serial.parser);
}

const std::array<Backend<Kind::kTmi>, 4> kTmi = {{
    {"serial", "a proton/Overhauser magnetometer on a serial port", "", OpenSerial,
     CheckSerial},
    {"modbus", "a magnetometer with a Modbus interface", "libmodbus",
     If(kModbus, OpenModbusTmi), CheckModbusTmi},
    {"sim", "a simulated magnetometer writing into a pty", "", OpenSimTmi, CheckParser,
     false, true},
    {"replay", "a capture played back", "", OpenReplayTmi, CheckParser, true},
}};

// ---- gnss
Result<std::unique_ptr<gnss::GnssSource>> OpenGpsd(const GnssSettings& s) {
  return gnss::OpenGpsd(s.gpsd);
}
Result<std::unique_ptr<gnss::GnssSource>> OpenSimGnss(const GnssSettings& s) {
  return gnss::MakeSimGnss(s.sim);
}
Result<std::unique_ptr<gnss::GnssSource>> OpenReplayGnss(const GnssSettings& s) {
  if (!s.playback) return NoCapture<Kind::kGnss>();
  return s.playback->ReplayGnss(s.real_time);
}
Result<std::unique_ptr<gnss::GnssSource>> OpenNoGnss(const GnssSettings&) {
  return gnss::MakeNoGnss();
}

const std::array<Backend<Kind::kGnss>, 4> kGnss = {{
    {"gpsd", "a receiver through gpsd (TPV reports over its socket)", "libgps",
     If(kGps, OpenGpsd)},
    {"sim", "a simulated receiver driving a survey pattern", "", OpenSimGnss,
     CheckSimGnss, false, true},
    {"replay", "a capture played back", "", OpenReplayGnss, nullptr, true},
    {"none", "no receiver: frames carry no position", "", OpenNoGnss},
}};

template <Kind K>
void AddInfos(std::vector<BackendInfo>* out) {
  for (const Backend<K>& b : Backends<K>())
    out->push_back(
        {K, b.name, b.what, b.needs, b.open != nullptr, b.plays_capture, b.simulated});
}

template <Kind... Ks>
std::vector<BackendInfo> Infos(KindList<Ks...>) {
  std::vector<BackendInfo> out;
  (AddInfos<Ks>(&out), ...);
  return out;
}

template <Kind... Ks>
std::string_view NameOf(Kind k, KindList<Ks...>) {
  std::string_view name = "?";
  ((k == Ks ? (name = KindOf<Ks>::kName, 0) : 0), ...);
  return name;
}

}  // namespace

template <>
std::span<const Backend<Kind::kAdc>> Backends<Kind::kAdc>() {
  return kAdc;
}
template <>
std::span<const Backend<Kind::kPlatform>> Backends<Kind::kPlatform>() {
  return kPlatform;
}
template <>
std::span<const Backend<Kind::kTmi>> Backends<Kind::kTmi>() {
  return kTmi;
}

template <>
std::span<const Backend<Kind::kGnss>> Backends<Kind::kGnss>() {
  return kGnss;
}

std::string_view KindName(Kind k) { return NameOf(k, EveryKind{}); }

std::vector<BackendInfo> AllBackends() { return Infos(EveryKind{}); }

std::string BackendNames(Kind kind) {
  std::string known;
  for (const BackendInfo& b : AllBackends()) {
    if (b.kind == kind) known += (known.empty() ? "" : ", ") + std::string(b.name);
  }
  return known;
}

std::string NotCompiledIn(Kind kind, std::string_view name, std::string_view needs) {
  return "driver " + std::string(name) + " for the " + std::string(KindName(kind)) +
         " is not compiled in (needs " + std::string(needs) + ")";
}

std::string UnknownBackend(Kind kind, std::string_view name) {
  return "unknown driver '" + std::string(name) + "' for the " +
         std::string(KindName(kind)) + " (known: " + BackendNames(kind) + ")";
}

bool PlaysCapture(Kind kind, std::string_view name) {
  for (const BackendInfo& b : AllBackends())
    if (b.kind == kind && b.name == name) return b.plays_capture;
  return false;
}

bool IsSimulated(Kind kind, std::string_view name) {
  for (const BackendInfo& b : AllBackends())
    if (b.kind == kind && b.name == name) return b.simulated;
  return false;
}

Status CheckBackend(Kind kind, std::string_view name) {
  for (const BackendInfo& b : AllBackends()) {
    if (b.kind != kind || b.name != name) continue;
    if (b.built) return Status::Ok();
    return Error(NotCompiledIn(kind, b.name, b.needs));
  }
  return Error(UnknownBackend(kind, name));
}

}  // namespace tensorcal::drivers
