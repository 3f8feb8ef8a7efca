// The backends of each device kind, by the names the config uses, each row with
// the function that opens it: the one place that turns a driver name into a
// device, for the daemon and the operator tools alike. A backend that was
// compiled out keeps its row with a null open function, so the user is told
// "driver usb for the adc is not compiled in (needs libusb-1.0)" rather than
// "unknown driver", in the same words wherever the name came from.
//
//   AdcSettings s;
//   s.adc = options;
//   Result<std::unique_ptr<adc::AdcDevice>> dev = Open<Kind::kAdc>("sim", s);
//
// Adding a device kind: one Kind value, its KindOf<> (device, settings, name),
// the kind in EveryKind, and its table of rows in registry.cc. Adding a backend
// to a kind: its own file and one row (drivers/template/template_driver.h).
#pragma once

#include <functional>
#include <memory>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "common/result.h"
#include "drivers/adc/adc.h"
#include "drivers/adc/sim_adc.h"
#include "drivers/gnss/gnss.h"
#include "drivers/platform/manual_platform.h"
#include "drivers/platform/platform.h"
#include "drivers/tmi/modbus_tmi.h"
#include "drivers/tmi/sim_tmi.h"
#include "drivers/tmi/tmi.h"

namespace tensorcal::drivers {

enum class Kind { kAdc, kPlatform, kTmi, kGnss };

// A capture played back, for the "replay" row of every kind. It lives above
// drivers/ (capture::Recording implements it), so the table can hold the replay
// rows without including capture/. Belongs to the thread that opens devices.
class Playback {
 public:
  virtual ~Playback() = default;
  virtual Result<std::unique_ptr<adc::AdcDevice>> ReplayAdc(bool real_time) = 0;
  virtual Result<std::unique_ptr<tmi::TmiSource>> ReplayTmi(
      bool real_time, const tmi::ParserOptions& parser) = 0;
  virtual Result<std::unique_ptr<platform::Platform>> ReplayPlatform() = 0;
  virtual Result<std::unique_ptr<gnss::GnssSource>> ReplayGnss(bool real_time) = 0;
};

// What the backends of the card are opened with; each reads its own members.
struct AdcSettings {
  adc::AdcOptions adc;                 // every backend: channels, range, rate
  adc::SimAdcOptions sim;              // "sim": the physics (its .adc is `adc`)
  std::shared_ptr<Playback> playback;  // "replay": the capture (null: none)
  bool real_time = true;               // "replay": paced by the records' times
};

struct TmiSettings {
  tmi::SerialOptions serial;           // "serial"; "sim" takes its parser and speed
  tmi::ModbusTmiOptions modbus;        // "modbus"
  tmi::SimTmiOptions sim;              // "sim": the instrument behind the pty
  std::shared_ptr<Playback> playback;  // "replay"; parsed with serial.parser
  bool real_time = true;
};

struct PlatformSettings {
  // "modbus" and "sim" (whose endpoint the caller points at its simulator).
  platform::PlatformOptions platform;
  platform::StillnessDetector* stillness = nullptr;  // "manual": lent, outlives it
  std::function<void(const std::string&)> say;       // "manual": tells the operator
  std::shared_ptr<Playback> playback;                // "replay"
};

struct GnssSettings {
  gnss::GpsdOptions gpsd;              // "gpsd"
  gnss::SimGnssOptions sim;            // "sim": the survey pattern
  std::shared_ptr<Playback> playback;  // "replay"
  bool real_time = true;
};

// The device and settings types of each kind, and its name in the config.
template <Kind K>
struct KindOf;
template <>
struct KindOf<Kind::kAdc> {
  using Device = adc::AdcDevice;
  using Settings = AdcSettings;
  static constexpr std::string_view kName = "adc";
};
template <>
struct KindOf<Kind::kPlatform> {
  using Device = platform::Platform;
  using Settings = PlatformSettings;
  static constexpr std::string_view kName = "platform";
};
template <>
struct KindOf<Kind::kTmi> {
  using Device = tmi::TmiSource;
  using Settings = TmiSettings;
  static constexpr std::string_view kName = "tmi";
};

template <>
struct KindOf<Kind::kGnss> {
  using Device = gnss::GnssSource;
  using Settings = GnssSettings;
  static constexpr std::string_view kName = "gnss";
};

template <Kind... Ks>
struct KindList {};
// Every kind, for the listings and CheckBackend.
using EveryKind = KindList<Kind::kAdc, Kind::kPlatform, Kind::kTmi, Kind::kGnss>;

template <Kind K>
using DeviceOf = typename KindOf<K>::Device;
template <Kind K>
using SettingsOf = typename KindOf<K>::Settings;

// What the config check finds wrong with the settings a backend would be
// opened with: the key within the kind's table ("endpoint") and why.
struct SettingsProblem {
  std::string key, why;
  bool operator==(const SettingsProblem&) const = default;
};

// One row: a backend of kind K.
template <Kind K>
struct Backend {
  std::string_view name;   // as in the config: driver = "usb"
  std::string_view what;   // one line for `--help` and errors
  std::string_view needs;  // what building it requires ("" : nothing)
  // Opens the device at once, so a missing one is reported by name; null when
  // the backend was compiled out.
  Result<std::unique_ptr<DeviceOf<K>>> (*open)(const SettingsOf<K>&) = nullptr;
  // What --check-config finds wrong with its settings (its own options'
  // IsValid); null: nothing to check. Run on settings without playback.
  std::vector<SettingsProblem> (*check)(const SettingsOf<K>&) = nullptr;
  bool plays_capture = false;  // it plays [adc] capture ("replay")
  bool simulated = false;      // the daemon simulates the device ("sim")
};

// The table of kind K, in the order `--help` lists them (registry.cc).
template <Kind K>
std::span<const Backend<K>> Backends();
template <>
std::span<const Backend<Kind::kAdc>> Backends<Kind::kAdc>();
template <>
std::span<const Backend<Kind::kPlatform>> Backends<Kind::kPlatform>();
template <>
std::span<const Backend<Kind::kTmi>> Backends<Kind::kTmi>();
template <>
std::span<const Backend<Kind::kGnss>> Backends<Kind::kGnss>();

// A row of any kind, for listings and messages.
struct BackendInfo {
  Kind kind;
  std::string_view name, what, needs;
  bool built;  // false: compiled out (a library was missing)
  bool plays_capture = false, simulated = false;
};

std::string_view KindName(Kind k);
// Every row of every kind, kinds in EveryKind order.
std::vector<BackendInfo> AllBackends();
// "usb, sim, replay": the names of a kind, for `--help` and messages.
std::string BackendNames(Kind kind);
// Ok when `name` is a built backend of `kind`; otherwise why not, in the words
// every caller shows.
Status CheckBackend(Kind kind, std::string_view name);

// The row's properties, by name (false for a name no row has).
bool PlaysCapture(Kind kind, std::string_view name);
bool IsSimulated(Kind kind, std::string_view name);

// The row called `name` in `rows`, or the message CheckBackend gives. Exposed
// with its rows as a parameter so a test can hold a compiled-out row to it.
template <Kind K>
Result<const Backend<K>*> FindBackend(std::span<const Backend<K>> rows,
                                      std::string_view name);

// Opens backend `name` of kind K: the one dispatch on driver names.
template <Kind K>
Result<std::unique_ptr<DeviceOf<K>>> Open(std::string_view name,
                                          const SettingsOf<K>& settings) {
  Result<const Backend<K>*> row = FindBackend<K>(Backends<K>(), name);
  if (!row) return Error(row.error());
  return (*row)->open(settings);
}

// The check of backend `name`'s row on the settings it would be opened with;
// nothing for a name without a built row (CheckBackend says why).
template <Kind K>
std::vector<SettingsProblem> CheckSettings(std::string_view name,
                                           const SettingsOf<K>& settings) {
  Result<const Backend<K>*> row = FindBackend<K>(Backends<K>(), name);
  if (!row || !(*row)->check) return {};
  return (*row)->check(settings);
}

// The messages, shared by FindBackend and CheckBackend.
std::string NotCompiledIn(Kind kind, std::string_view name, std::string_view needs);
std::string UnknownBackend(Kind kind, std::string_view name);

template <Kind K>
Result<const Backend<K>*> FindBackend(std::span<const Backend<K>> rows,
                                      std::string_view name) {
  for (const Backend<K>& b : rows) {
    if (b.name != name) continue;
    if (!b.open) return Error(NotCompiledIn(K, b.name, b.needs));
    return &b;
  }
  return Error(UnknownBackend(K, name));
}

}  // namespace tensorcal::drivers
