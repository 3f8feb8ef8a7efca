// The daemon's configuration: its key table, and reading, checking and comparing.
#include "daemon/config.h"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <limits>
#include <set>
#include <type_traits>

#include "calib/method_table.h"
#include "drivers/modbus_endpoint.h"
#include "drivers/registry.h"
#include "drivers/tmi/line_parser.h"
#include "formats/atomic_file.h"
#include "formats/posture_csv.h"
#include "formats/quality_gates_toml.h"
#include "formats/scenario_toml.h"

namespace tensorcal::daemon {
namespace {

namespace fs = std::filesystem;
using formats::Boolean;
using formats::Choice;
using formats::Integer;
using formats::Key;
using formats::KeyRange;
using formats::KeyValue;
using formats::Number;
using formats::Reload;
using formats::Text;

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr KeyRange kPositive{0, kInf, true};
constexpr KeyRange kNonNegative{0, kInf, false};
constexpr KeyRange kOffOrAfter{-1, kInf, false};  // -1: never
// The largest posture plan a session takes (random:N): beyond it a session
// would run for weeks and its plan alone would not fit in memory.
constexpr int kMaxPlan = 10000;

// "12" → 12 when the whole text is a number within lo..hi.
std::optional<long> WholeNumber(const std::string& s, long lo, long hi) {
  if (s.empty() || s.size() > 9 || s.find_first_not_of("0123456789") != std::string::npos)
    return std::nullopt;
  const long v = std::stol(s);
  if (v < lo || v > hi) return std::nullopt;
  return v;
}

// "" when s is ADDRESS:PORT with a numeric IPv4 address and a port 0..65535.
std::string CheckIpv4Port(const std::string& s) {
  const size_t colon = s.rfind(':');
  in_addr a{};
  if (colon == std::string::npos || colon == 0 ||
      inet_pton(AF_INET, s.substr(0, colon).c_str(), &a) != 1)
    return "expected ADDRESS:PORT with a numeric IPv4 address, e.g. 127.0.0.1:4850";
  if (!WholeNumber(s.substr(colon + 1), 0, 65535))
    return "expected ADDRESS:PORT with a port 0..65535, e.g. 127.0.0.1:4850";
  return "";
}

// "" when e is tcp://HOST[:PORT] (port 1..65535) or rtu:/dev/….
std::string CheckEndpoint(const std::string& e) {
  if (e.rfind("rtu:", 0) == 0) return e.size() > 4 ? "" : "expected rtu:/dev/ttyX";
  if (e.rfind("tcp://", 0) != 0) return "expected tcp://HOST:PORT or rtu:/dev/ttyX";
  const std::string hp = e.substr(6);
  const size_t colon = hp.rfind(':');
  if (hp.empty() || colon == 0) return "expected tcp://HOST:PORT, with a host";
  if (colon != std::string::npos && !WholeNumber(hp.substr(colon + 1), 0, 65535))
    return "expected tcp://HOST:PORT with a port 0..65535";
  return "";
}

// "" when s is HOST:PORT, as gpsd's clients take it.
std::string CheckGpsdServer(const std::string& s) {
  drivers::gnss::GpsdOptions o;
  o.server = s;
  std::string why;
  return o.IsValid(&why) ? "" : why.substr(why.find(':') + 2);
}

std::string CheckPlan(const std::string& p) {
  if (p == "experiment" || p == "paper" || p == "sweeps") return "";
  if (p.rfind("random:", 0) == 0 && WholeNumber(p.substr(7), 10, kMaxPlan)) return "";
  return "expected experiment, paper, sweeps or random:N (N in 10.." +
         std::to_string(kMaxPlan) + ")";
}

std::string CheckSessionName(const std::string& s) {
  if (s.find('/') != std::string::npos || s == "." || s == "..")
    return "a session name is a folder name: no '/', not . or ..";
  return "";
}

// calibration.combine: earlier sessions' names, each once.
Key<Config> CombineKey() {
  Key<Config> k = formats::TextList<Config>(
      "calibration.combine", [](auto& c) -> auto& { return c.combine; }, {},
      "earlier sessions whose postures the calibration joins", Reload::kNextSession);
  k.spec.check = [](const KeyValue& v) {
    const auto& l = std::get<std::vector<std::string>>(v);
    for (const std::string& s : l) {
      if (s.empty()) return std::string("expected session names, not \"\"");
      if (std::string why = CheckSessionName(s); !why.empty()) return s + ": " + why;
    }
    if (std::set<std::string>(l.begin(), l.end()).size() != l.size())
      return std::string("a session is named twice");
    return std::string();
  };
  return k;
}

// A string with a check of its own.
Key<Config> Checked(Key<Config> k, std::string (*check)(const std::string&)) {
  k.spec.check = [check](const KeyValue& v) { return check(std::get<std::string>(v)); };
  return k;
}

// adc.channel_of: 12 distinct channels (s1x, s1y, s1z, s2x, … s4z).
Key<Config> ChannelOf() {
  formats::KeySpec s{"adc.channel_of",
                     formats::KeyType::kIntList,
                     std::vector<int64_t>{0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11},
                     {0, 15},
                     12,
                     {},
                     "s1x s1y s1z s2x … s4z",
                     Reload::kReopen,
                     {}};
  s.check = [](const KeyValue& v) {
    const auto& l = std::get<std::vector<int64_t>>(v);
    return std::set<int64_t>(l.begin(), l.end()).size() == l.size()
               ? std::string()
               : std::string("expected 12 different channels: each axis has its own");
  };
  return {std::move(s),
          [](const Config& c) {
            return KeyValue(
                std::vector<int64_t>(c.rig.channel_of.begin(), c.rig.channel_of.end()));
          },
          [](Config* c, const KeyValue& v) {
            const auto& l = std::get<std::vector<int64_t>>(v);
            for (size_t k = 0; k < 12; ++k) c->rig.channel_of[k] = static_cast<int>(l[k]);
          }};
}

// adc.nt_per_v: one scale for every channel, or 16.
Key<Config> NtPerV() {
  formats::KeySpec s{"adc.nt_per_v",
                     formats::KeyType::kNumberList,
                     std::vector<double>{10000},
                     kPositive,
                     16,
                     {},
                     "or 16 values, one per channel",
                     Reload::kReopen,
                     {}};
  return {std::move(s),
          [](const Config& c) {
            const auto& a = c.rig.nt_per_v;
            if (std::all_of(a.begin(), a.end(), [&](double x) { return x == a[0]; }))
              return KeyValue(std::vector<double>{a[0]});
            return KeyValue(std::vector<double>(a.begin(), a.end()));
          },
          [](Config* c, const KeyValue& v) {
            const auto& l = std::get<std::vector<double>>(v);
            for (size_t k = 0; k < 16; ++k)
              c->rig.nt_per_v[k] = l.size() == 1 ? l[0] : l[k];
          }};
}

template <typename F>
Key<Config> DriverKey(std::string name, drivers::Kind kind, F field, std::string def,
                      std::string comment, Reload reload) {
  Key<Config> k = Text<Config>(std::move(name), field, std::move(def), {},
                               std::move(comment), reload);
  k.spec.check = [kind](const KeyValue& v) {
    const Status s = drivers::CheckBackend(kind, std::get<std::string>(v));
    return s ? std::string() : s.error();
  };
  return k;
}

std::vector<Key<Config>> DaemonAndAdcKeys() {
  std::vector<Key<Config>> k = {
      Checked(Text<Config>(
                  "daemon.state_dir", [](auto& c) -> auto& { return c.state_dir; },
                  "/var/lib/tensorcal", {}, "sessions/, calibrations/, captures/"),
              [](const std::string& s) {
                return s.empty() ? std::string("expected a folder, not \"\"")
                                 : std::string();
              }),
      Text<Config>(
          "daemon.log_level", [](auto& c) -> auto& { return c.log_level; }, "info",
          {"trace", "debug", "info", "warn", "error"}, "trace, debug, info, warn, error",
          Reload::kLive),
      DriverKey(
          "adc.driver", drivers::Kind::kAdc,
          [](auto& c) -> auto& { return c.adc_driver; }, "usb", "usb | sim | replay",
          Reload::kReopen),
  };
  // The card's own keys (drivers/adc/adc.h), then the rig's channel map.
  for (Key<Config>& a : formats::LiftKeys<Config>(
           drivers::adc::AdcKeys("adc."), [](auto& c) -> auto& { return c.adc; }))
    k.push_back(std::move(a));
  std::vector<Key<Config>> rest = {
      ChannelOf(),
      NtPerV(),
      Text<Config>(
          "adc.capture", [](auto& c) -> auto& { return c.replay_capture; }, "", {},
          "driver = \"replay\": the capture to play", Reload::kReopen),
      Number<Config>(
          "adc.sim_unplug_at_s", [](auto& c) -> auto& { return c.sim_unplug_at_s; }, -1,
          kOffOrAfter, "sim: unplug the card this long after start (-1: never)",
          Reload::kReopen),
      Number<Config>(
          "adc.sim_unplug_for_s", [](auto& c) -> auto& { return c.sim_unplug_for_s; }, 1,
          kPositive, "sim: and plug it back after this long", Reload::kReopen),
      Text<Config>(
          "adc.sim_scenario", [](auto& c) -> auto& { return c.sim_scenario; }, "", {},
          "sim: a scenario TOML (presets, noise, temperature); \"\": the paper's",
          Reload::kReopen),
  };
  for (Key<Config>& r : rest) k.push_back(std::move(r));
  return k;
}

// A list of whole numbers or numbers of any length (`check` bounds it).
template <typename E, typename F>
Key<Config> List(std::string name, F field, std::vector<E> def, KeyRange range,
                 std::string comment, std::string (*check)(const std::vector<E>&)) {
  constexpr bool kInt = std::is_same_v<E, int64_t>;
  formats::KeySpec s{
      std::move(name),
      kInt ? formats::KeyType::kIntList : formats::KeyType::kNumberList,
      def,
      range,
      0,
      {},
      std::move(comment),
      Reload::kReopen,
      [check](const KeyValue& v) { return check(std::get<std::vector<E>>(v)); }};
  return {
      std::move(s), [field](const Config& c) { return KeyValue(field(c)); },
      [field](Config* c, const KeyValue& v) { field(*c) = std::get<std::vector<E>>(v); }};
}

std::string OneToFourChannels(const std::vector<int64_t>& l) {
  if (l.empty() || l.size() > 4) return "expected 1 to 4 channels, one per head";
  if (std::set<int64_t>(l.begin(), l.end()).size() != l.size())
    return "expected different channels: each head has its own";
  return "";
}

std::string OneToFourNumbers(const std::vector<double>& l) {
  return l.empty() || l.size() > 4 ? "expected 1 to 4 numbers: one for all, or per head"
                                   : "";
}

// [temperature]: the heads' temperature sensors on the card's free channels.
std::vector<Key<Config>> TemperatureKeys() {
  const KeyRange any;
  return {
      Text<Config>(
          "temperature.source", [](auto& c) -> auto& { return c.temperature_source; },
          "none", {"none", "adc"}, "none | adc (the card's free channels)",
          Reload::kReopen),
      List<int64_t>(
          "temperature.channels", [](auto& c) -> auto& { return c.temperature_channels; },
          std::vector<int64_t>{12, 13, 14, 15}, {0, 15},
          "ADC channel of head 1..4 (fewer: the rest take their mean)",
          OneToFourChannels),
      List<double>(
          "temperature.c_per_v", [](auto& c) -> auto& { return c.temperature_c_per_v; },
          std::vector<double>{100}, any, "°C per volt: one for all, or per channel",
          OneToFourNumbers),
      List<double>(
          "temperature.offset_C", [](auto& c) -> auto& { return c.temperature_offset_C; },
          std::vector<double>{0}, any, "°C at 0 V: one for all, or per channel",
          OneToFourNumbers),
      Number<Config>(
          "temperature.smooth_s",
          [](auto& c) -> auto& { return c.rig.temperature.smooth_s; }, 10, {0, 3600},
          "moving-average window", Reload::kReopen),
      Number<Config>(
          "temperature.max_predicted_error_nT",
          [](auto& c) -> auto& { return c.rig.temperature.max_predicted_error_nT; }, 0.5,
          kNonNegative,
          "beyond the calibrated range: out of range when the predicted error is above",
          Reload::kReopen),
      Number<Config>(
          "temperature.margin_C",
          [](auto& c) -> auto& { return c.rig.temperature.margin_C; }, 5, kNonNegative,
          "without a predicted error: out of range beyond the calibrated range by more",
          Reload::kReopen),
  };
}

// tmi.baud: a rate the serial driver can set.
Key<Config> Baud() {
  Key<Config> k = Integer<Config>(
      "tmi.baud", [](auto& c) -> auto& { return c.tmi_serial.baud; }, 115200,
      {50, 4000000}, "", Reload::kReopen);
  k.spec.check = [](const KeyValue& v) {
    drivers::tmi::SerialOptions o;
    o.device = "-";
    o.baud = static_cast<int>(std::get<int64_t>(v));
    std::string why;
    return o.IsValid(&why) ? std::string() : why;
  };
  return k;
}

std::vector<Key<Config>> DeviceKeys() {
  using drivers::tmi::LineFormat;
  const Reload kSession = Reload::kNextSession;
  return {
      Text<Config>(
          "geometry.layout", [](auto& c) -> auto& { return c.layout; }, "planar-cross",
          {"planar-cross"}, "the only one supported", Reload::kReopen),
      Number<Config>(
          "geometry.baseline_m", [](auto& c) -> auto& { return c.rig.baseline_m; }, 0.5,
          kPositive, "between opposite sensors", Reload::kReopen),
      Number<Config>(
          "geometry.height_m", [](auto& c) -> auto& { return c.height_m; }, 0.4, {0, 100},
          "the sensors above the ground surface (target depths are below it)",
          Reload::kReopen),
      DriverKey(
          "platform.driver", drivers::Kind::kPlatform,
          [](auto& c) -> auto& { return c.platform_driver; }, "modbus",
          "modbus | sim | manual | replay", Reload::kRestart),
      Checked(
          Text<Config>(
              "platform.endpoint", [](auto& c) -> auto& { return c.platform.endpoint; },
              "tcp://192.168.1.20:502", {},
              "or \"rtu:/dev/ttyUSB1\"; sim: where it listens", kSession),
          CheckEndpoint),
      Integer<Config>(
          "platform.unit_id", [](auto& c) -> auto& { return c.platform.map.unit_id; }, 1,
          {0, 247}, "Modbus unit", kSession),
      Boolean<Config>(
          "platform.high_word_first",
          [](auto& c) -> auto& { return c.platform.map.high_word_first; }, true, "",
          kSession),
      Number<Config>(
          "platform.units_per_degree",
          [](auto& c) -> auto& { return c.platform.map.units_per_degree; }, 1000,
          kPositive, "millidegrees", kSession),
      Integer<Config>(
          "platform.timeout_ms",
          [](auto& c) -> auto& { return c.platform.response_timeout_ms; }, 500,
          {1, 60000}, "for one reply", kSession),
      Integer<Config>(
          "platform.retries", [](auto& c) -> auto& { return c.platform.retries; }, 3,
          {0, 100}, "after a timeout", kSession),
      Number<Config>(
          "platform.tolerance_deg",
          [](auto& c) -> auto& { return c.platform.tolerance_deg; }, 0.05, kPositive,
          "arrived when this close", kSession),
      Number<Config>(
          "platform.sim_silent_after_s",
          [](auto& c) -> auto& { return c.sim_platform_silent_after_s; }, -1, kOffOrAfter,
          "sim: stop answering this long after start (-1: never)"),
      Number<Config>(
          "platform.sim_silent_for_s",
          [](auto& c) -> auto& { return c.sim_platform_silent_for_s; }, -1, kOffOrAfter,
          "sim: and answer again after this long (-1: never)"),
      DriverKey(
          "tmi.driver", drivers::Kind::kTmi,
          [](auto& c) -> auto& { return c.tmi_driver; }, "serial",
          "serial | modbus | sim | replay", Reload::kReopen),
      Text<Config>(
          "tmi.device", [](auto& c) -> auto& { return c.tmi_serial.device; },
          "/dev/ttyUSB0", {}, "", Reload::kReopen),
      Baud(),
      Choice<Config>(
          "tmi.parity", [](auto& c) -> auto& { return c.tmi_serial.parity; },
          std::vector<std::pair<std::string, char>>{{"N", 'N'}, {"E", 'E'}, {"O", 'O'}},
          "N", "N, E or O", Reload::kReopen),
      Choice<Config>(
          "tmi.format", [](auto& c) -> auto& { return c.tmi_serial.parser.format; },
          drivers::tmi::LineFormatNames(), "gsm19", "gsm19 | g882 | regex",
          Reload::kReopen),
      Text<Config>(
          "tmi.regex", [](auto& c) -> auto& { return c.tmi_serial.parser.regex; }, "", {},
          "with format = \"regex\": (?<field>…) (?<quality>…)", Reload::kReopen),
      Integer<Config>(
          "tmi.min_quality",
          [](auto& c) -> auto& { return c.tmi_serial.parser.min_quality; }, 50,
          {0, 100000}, "readings below are dropped", Reload::kReopen),
      Checked(Text<Config>(
                  "tmi.endpoint", [](auto& c) -> auto& { return c.tmi_modbus.endpoint; },
                  "tcp://127.0.0.1:1503", {}, "driver = \"modbus\"", Reload::kReopen),
              CheckEndpoint),
      Integer<Config>(
          "tmi.field_register",
          [](auto& c) -> auto& { return c.tmi_modbus.field_register; }, 0, {0, 65534},
          "input registers N, N+1", Reload::kReopen),
      Boolean<Config>(
          "tmi.float32", [](auto& c) -> auto& { return c.tmi_modbus.float32; }, true,
          "false: int32 counts", Reload::kReopen),
      Number<Config>(
          "tmi.sim_garbage", [](auto& c) -> auto& { return c.sim_tmi_garbage; }, 0,
          {0, 1}, "sim: fraction of lines that are noise", Reload::kReopen),
  };
}

// [gnss]: the receiver (drivers/gnss/gnss.h); every key reopens it.
std::vector<Key<Config>> GnssKeys() {
  const drivers::gnss::SimGnssOptions d;
  const Reload kReopen = Reload::kReopen;
  auto sim = [&](const char* name, auto field, double def, KeyRange range,
                 const char* comment) {
    return Number<Config>(name, field, def, range, comment, kReopen);
  };
  return {
      DriverKey(
          "gnss.driver", drivers::Kind::kGnss,
          [](auto& c) -> auto& { return c.gnss_driver; }, "none",
          "gpsd | sim | replay | none", kReopen),
      Checked(Text<Config>(
                  "gnss.server", [](auto& c) -> auto& { return c.gnss_gpsd.server; },
                  "127.0.0.1:2947", {}, "gpsd's HOST:PORT", kReopen),
              CheckGpsdServer),
      Number<Config>(
          "gnss.stale_s", [](auto& c) -> auto& { return c.gnss_stale_s; }, 2, kPositive,
          "a frame further than this from its fix is marked stale", kReopen),
      Number<Config>(
          "gnss.heading_offset_deg",
          [](auto& c) -> auto& { return c.gnss_heading_offset_deg; }, 0, {-180, 180},
          "the rig's x axis from the course over ground (a rig mounted askew)", kReopen),
      sim(
          "gnss.sim_origin_lat",
          [](auto& c) -> auto& { return c.gnss_sim.origin_lat_deg; }, d.origin_lat_deg,
          {-89, 89}, "sim: where the first line starts, degrees"),
      sim(
          "gnss.sim_origin_lon",
          [](auto& c) -> auto& { return c.gnss_sim.origin_lon_deg; }, d.origin_lon_deg,
          {-180, 180}, ""),
      sim(
          "gnss.sim_heading_deg", [](auto& c) -> auto& { return c.gnss_sim.heading_deg; },
          d.heading_deg, {-360, 360}, "sim: of the first line, from north"),
      sim(
          "gnss.sim_speed_m_s", [](auto& c) -> auto& { return c.gnss_sim.speed_m_s; },
          d.speed_m_s, kPositive, "sim: along the lines"),
      sim(
          "gnss.sim_line_length_m",
          [](auto& c) -> auto& { return c.gnss_sim.line_length_m; }, d.line_length_m,
          kPositive, "sim: of each line"),
      sim(
          "gnss.sim_line_spacing_m",
          [](auto& c) -> auto& { return c.gnss_sim.line_spacing_m; }, d.line_spacing_m,
          kPositive, "sim: between neighbouring lines"),
      sim(
          "gnss.sim_rate_hz", [](auto& c) -> auto& { return c.gnss_sim.rate_hz; },
          d.rate_hz, {0, 100, true}, "sim: fixes per second"),
  };
}

// Every output row's keys (daemon/sink_table.h), bound into Config::sinks.
std::vector<Key<Config>> SinkKeys() {
  std::vector<Key<Config>> out;
  for (const SinkRow& row : SinkRows())
    for (Key<Config>& k : formats::LiftKeys<Config>(
             row.keys(), [](auto& c) -> auto& { return c.sinks; }))
      out.push_back(std::move(k));
  return out;
}

// [targets]: the live target chain (locate/, docs/targets.md); a change restarts it.
std::vector<Key<Config>> TargetKeys() {
  const locate::Options d;
  const formats::KeyRange positive{0, std::numeric_limits<double>::infinity(), true};
  auto number = [&](const char* name, auto field, double def, formats::KeyRange range,
                    const char* comment) {
    return Number<Config>(name, field, def, range, comment, Reload::kReopen);
  };
  return {
      Boolean<Config>(
          "targets.enabled", [](auto& c) -> auto& { return c.targets_enabled; }, false,
          "find buried targets live: TARGET lines, MQTT, GeoJSON beside the NetCDF",
          Reload::kReopen),
      number(
          "targets.threshold_sigma",
          [](auto& c) -> auto& { return c.targets.threshold_sigma; }, d.threshold_sigma,
          positive, "detection threshold, in σ of the noise floor of μ"),
      number(
          "targets.window_m", [](auto& c) -> auto& { return c.targets.window_m; },
          d.window_m, {1, 1000}, "background and fit window along the track, m"),
      number(
          "targets.min_separation_m",
          [](auto& c) -> auto& { return c.targets.min_separation_m; }, d.min_separation_m,
          positive, "two peaks closer than this are one target, m"),
      number(
          "targets.max_depth_m", [](auto& c) -> auto& { return c.targets.max_depth_m; },
          d.max_depth_m, positive, "deeper fits are rejected, m below the ground"),
  };
}

// [sampler] and [calibration], its quality gates too.
std::vector<Key<Config>> SessionKeys() {
  const Reload kSession = Reload::kNextSession;
  std::vector<std::pair<std::string, calib::Method>> methods;
  for (const calib::MethodRow& m : calib::Methods())  // calib/method_table.h
    methods.emplace_back(m.name, m.method);
  std::vector<Key<Config>> k = {
      Number<Config>(
          "sampler.window_s", [](auto& c) -> auto& { return c.window_s; }, 2.0,
          {0, 3600, true}, "averaging window per posture", kSession),
      Number<Config>(
          "sampler.still_sd_nT", [](auto& c) -> auto& { return c.still_sd_nT; }, 3.0,
          kPositive, "still: every axis' sd below this …"),
      Number<Config>(
          "sampler.still_hold_s", [](auto& c) -> auto& { return c.still_hold_s; }, 0.5,
          {0, 3600}, "… for this long"),
      Number<Config>(
          "sampler.move_timeout_s", [](auto& c) -> auto& { return c.move_timeout_s; }, 60,
          {0, 86400, true}, "", kSession),
      Integer<Config>(
          "sampler.max_retries", [](auto& c) -> auto& { return c.max_retries; }, 2,
          {0, 100}, "of a posture before it is dropped", kSession),
      Number<Config>(
          "sampler.outage_s", [](auto& c) -> auto& { return c.outage_s; }, 120,
          {0, 86400}, "a platform that fails is tried again this long", kSession),
      Checked(Text<Config>(
                  "calibration.session", [](auto& c) -> auto& { return c.session; }, "",
                  {}, "a new name starts a calibration session", kSession),
              CheckSessionName),
      Checked(Text<Config>(
                  "calibration.plan", [](auto& c) -> auto& { return c.plan; },
                  "experiment", {}, "experiment | paper | sweeps | random:N", kSession),
              CheckPlan),
      CombineKey(),
      Choice<Config>(
          "calibration.method", [](auto& c) -> auto& { return c.calibration.method; },
          methods, std::string(calib::MethodName(calib::DefaultMethod())), "", kSession),
      Boolean<Config>(
          "calibration.robust", [](auto& c) -> auto& { return c.calibration.robust; },
          true, "find and exclude outlier postures", kSession),
  };
  for (Key<Config>& g : formats::GateKeys<Config>(
           "calibration.quality.",
           [](auto& c) -> auto& { return c.calibration.gates; })) {
    g.spec.reload = kSession;
    k.push_back(std::move(g));
  }
  return k;
}

// [stream] and [capture], then every output row's keys and [targets].
std::vector<Key<Config>> OutputKeys() {
  std::vector<Key<Config>> k = {
      Checked(Text<Config>(
                  "stream.listen", [](auto& c) -> auto& { return c.listen; },
                  "127.0.0.1:4850", {}, "other addresses only when set here"),
              CheckIpv4Port),
      Number<Config>(
          "stream.output_rate_hz", [](auto& c) -> auto& { return c.output_rate_hz; }, 10,
          kPositive, "≤ adc.rate_hz", Reload::kLive),
      Integer<Config>(
          "stream.client_queue", [](auto& c) -> auto& { return c.client_queue; }, 1024,
          {16, 1 << 20}, "lines per client before it loses frames"),
      Integer<Config>(
          "stream.max_clients", [](auto& c) -> auto& { return c.max_clients; }, 64,
          {1, 4096}, "one more client is refused with an ERROR line"),
      Integer<Config>(
          "stream.accept_backoff_ms",
          [](auto& c) -> auto& { return c.accept_backoff_ms; }, 500, {1, 60000},
          "out of file descriptors: stop accepting this long"),
      Text<Config>(
          "stream.control_token_file",
          [](auto& c) -> auto& { return c.control_token_file; }, "", {},
          "a token file (mode 0600): accept the start_session command with it"),
      Boolean<Config>(
          "capture.enabled", [](auto& c) -> auto& { return c.capture; }, true,
          "record what the devices said"),
      Number<Config>(
          "capture.rotate_mb", [](auto& c) -> auto& { return c.capture_rotate_mb; }, 512,
          kPositive, ""),
      Number<Config>(
          "capture.rotate_h", [](auto& c) -> auto& { return c.capture_rotate_h; }, 6,
          kPositive, ""),
  };
  for (Key<Config>& o : SinkKeys()) k.push_back(std::move(o));
  for (Key<Config>& o : TargetKeys()) k.push_back(std::move(o));
  return k;
}

// Each backend's row checks the settings it would be opened with
// (drivers/registry.h), as the device set would give them.
void CheckBackends(const Config& c, formats::KeyReport* r) {
  using drivers::Kind;
  auto report = [r](std::string_view kind, const auto& problems) {
    for (const drivers::SettingsProblem& p : problems)
      r->Problem(std::string(kind) + "." + p.key, p.why);
  };
  drivers::PlatformSettings platform;
  platform.platform = c.platform;
  report("platform",
         drivers::CheckSettings<Kind::kPlatform>(c.platform_driver, platform));
  drivers::TmiSettings tmi;
  tmi.serial = c.tmi_serial;
  tmi.modbus = c.tmi_modbus;
  report("tmi", drivers::CheckSettings<Kind::kTmi>(c.tmi_driver, tmi));
  drivers::GnssSettings gnss;
  gnss.gpsd = c.gnss_gpsd;
  gnss.sim = c.gnss_sim;
  report("gnss", drivers::CheckSettings<Kind::kGnss>(c.gnss_driver, gnss));
}

// The checks that need more than one key, once every key is read.
void CheckTogether(const Config& c, formats::KeyReport* r) {
  std::string why;
  const SinkContext outputs{.state_dir = c.state_dir};
  for (const SinkRow& row : SinkRows()) {
    if (!row.enabled(c.sinks)) continue;
    if (std::string w = row.check(c.sinks, outputs); !w.empty())
      r->Problem(row.check_key, w);
  }
  using drivers::Kind;
  if ((drivers::PlaysCapture(Kind::kAdc, c.adc_driver) ||
       drivers::PlaysCapture(Kind::kTmi, c.tmi_driver) ||
       drivers::PlaysCapture(Kind::kPlatform, c.platform_driver) ||
       drivers::PlaysCapture(Kind::kGnss, c.gnss_driver)) &&
      c.replay_capture.empty())
    r->Problem("adc.capture", "driver replay needs the capture file to play");
  if (!c.adc.IsValid(&why)) r->Problem("adc.rate_hz", why);
  if (!c.rig.TemperatureIsValid(&why)) {
    r->Problem("temperature.channels", why);
  } else if (!c.rig.IsValid(&why)) {
    r->Problem("adc.channel_of", why);
  }
  if (c.temperature_source != "none") {
    const size_t n = c.temperature_channels.size();
    if (c.temperature_c_per_v.size() != 1 && c.temperature_c_per_v.size() != n)
      r->Problem("temperature.c_per_v", "expected one number, or one per channel");
    if (c.temperature_offset_C.size() != 1 && c.temperature_offset_C.size() != n)
      r->Problem("temperature.offset_C", "expected one number, or one per channel");
  }
  if (c.output_rate_hz > c.adc.rate_hz)
    r->Problem("stream.output_rate_hz",
               "must be ≤ adc.rate_hz (" + std::to_string(c.adc.rate_hz) + ")");
  CheckBackends(c, r);
  if (!c.calibration.gates.IsValid(&why)) r->Problem("calibration.quality", why);
  if (!c.session.empty() &&
      std::find(c.combine.begin(), c.combine.end(), c.session) != c.combine.end())
    r->Problem("calibration.combine", "names the session itself (" + c.session + ")");
}

// What the keys imply for other members.
void Derive(Config* c) {
  c->rig.first_channel = c->adc.first_channel;
  c->rig.last_channel = c->adc.last_channel;
  c->rig.range_v = c->adc.range_v;
  c->rig.rate_hz = c->adc.rate_hz;
  c->calibration.baseline_m = c->rig.baseline_m;
  c->rig.height_m = c->height_m;
  c->tmi_modbus.min_quality = c->tmi_serial.parser.min_quality;
  rig::TemperatureInputs& t = c->rig.temperature;
  t.channel.fill(-1);
  if (c->temperature_source == "none") return;
  auto each = [](const std::vector<double>& l, size_t n, double def) {
    return l.size() == 1 ? l[0] : n < l.size() ? l[n] : def;
  };
  for (size_t n = 0; n < 4; ++n) {
    if (n < c->temperature_channels.size())
      t.channel[n] = static_cast<int>(c->temperature_channels[n]);
    t.c_per_v[n] = each(c->temperature_c_per_v, n, 100);
    t.offset_C[n] = each(c->temperature_offset_C, n, 0);
  }
}

// "" when a TCP socket can be bound to the address of ADDRESS:PORT (port 0: the
// daemon's own port may be taken by the daemon itself, on reload).
std::string CanBind(const std::string& address) {
  sockaddr_in a{};
  a.sin_family = AF_INET;
  if (inet_pton(AF_INET, address.c_str(), &a.sin_addr) != 1) return "not an IPv4 address";
  const int fd = socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return std::strerror(errno);
  const int rc = bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof a);
  const int err = errno;
  close(fd);
  return rc == 0 ? "" : "cannot listen on " + address + ": " + std::strerror(err);
}

// "" when files can be made in dir, or in the nearest folder above it that exists.
std::string CanWriteFolder(const fs::path& dir) {
  std::error_code ec;
  fs::path p = fs::absolute(dir, ec);
  while (!p.empty() && !fs::exists(p, ec) && p != p.parent_path()) p = p.parent_path();
  if (!fs::is_directory(p, ec)) return p.string() + " is not a folder";
  const std::string probe = (p / ".tensorcal-probe-XXXXXX").string();
  std::vector<char> name(probe.begin(), probe.end());
  name.push_back('\0');
  const int fd = mkstemp(name.data());
  if (fd < 0)
    return "cannot " +
           std::string(p == fs::absolute(dir, ec) ? "write in " : "create it in ") +
           p.string() + ": " + std::strerror(errno);
  close(fd);
  unlink(name.data());
  return "";
}

// The checks of what would otherwise fail only at start.
void CheckHost(const Config& c, formats::KeyReport* r) {
  if (drivers::IsSimulated(drivers::Kind::kAdc, c.adc_driver) &&
      !c.sim_scenario.empty()) {
    if (auto f = formats::ReadScenarioToml(c.sim_scenario); !f)
      r->Problem("adc.sim_scenario", f.error());
  }
  for (const std::string& id : c.combine) {
    if (auto f = ReadCombinedSession(c.state_dir, id); !f)
      r->Problem("calibration.combine", f.error());
  }
  if (std::string why = CanWriteFolder(c.state_dir); !why.empty() && !c.state_dir.empty())
    r->Problem("daemon.state_dir", why);
  const std::string host = c.listen.substr(0, c.listen.rfind(':'));
  if (std::string why = CanBind(host); !why.empty() && CheckIpv4Port(c.listen).empty())
    r->Problem("stream.listen", why);
  if (drivers::IsSimulated(drivers::Kind::kPlatform, c.platform_driver) &&
      c.platform.endpoint.rfind("tcp://", 0) == 0) {
    const std::string hp = c.platform.endpoint.substr(6);
    if (std::string why = CanBind(hp.substr(0, hp.rfind(':'))); !why.empty())
      r->Problem("platform.endpoint", "the simulated platform: " + why);
  }
}

// One [[sim.target]] entry's number, checked; false (and a problem) otherwise.
bool TargetNumber(const toml::table& t, const char* key, const std::string& at, double lo,
                  double hi, formats::KeyReport* r, double* out) {
  const toml::node* n = t.get(key);
  const int line = static_cast<int>(t.source().begin.line);
  if (!n) {
    r->ProblemAt(line, at + "." + key, "missing");
    return false;
  }
  auto v = n->value<double>();
  if (!v || !(*v >= lo && *v <= hi)) {
    r->ProblemAt(
        static_cast<int>(n->source().begin.line), at + "." + key,
        "expected a number from " + std::to_string(lo) + " to " + std::to_string(hi));
    return false;
  }
  *out = *v;
  return true;
}

// [[sim.target]]: lat, lon, depth_m and moment_Am2 = [east, north, up] each.
void ReadSimTargets(const toml::table& root, formats::KeyReport* r,
                    std::vector<sim::BuriedTarget>* out) {
  const toml::node* node = root.at_path("sim.target").node();
  if (!node) return;
  const toml::array* list = node->as_array();
  if (!list) {
    r->ProblemAt(static_cast<int>(node->source().begin.line), "sim.target",
                 "expected [[sim.target]] tables");
    return;
  }
  for (size_t i = 0; i < list->size(); ++i) {
    const std::string at = "sim.target[" + std::to_string(i + 1) + "]";
    const toml::table* t = (*list)[i].as_table();
    if (!t) {
      r->ProblemAt(static_cast<int>((*list)[i].source().begin.line), at,
                   "expected a table");
      continue;
    }
    for (const auto& [k, v] : *t)
      if (k != "lat" && k != "lon" && k != "depth_m" && k != "moment_Am2")
        r->ProblemAt(static_cast<int>(v.source().begin.line), at + "." + std::string(k),
                     "unknown key (lat, lon, depth_m, moment_Am2)");
    sim::BuriedTarget b;
    bool ok = TargetNumber(*t, "lat", at, -89, 89, r, &b.lat_deg);
    ok = TargetNumber(*t, "lon", at, -180, 180, r, &b.lon_deg) && ok;
    ok = TargetNumber(*t, "depth_m", at, 0, 1000, r, &b.depth_m) && ok;
    const toml::array* m = t->get_as<toml::array>("moment_Am2");
    if (!m || m->size() != 3 ||
        (!m->is_homogeneous<double>() && !m->is_homogeneous<int64_t>())) {
      r->ProblemAt(static_cast<int>(t->source().begin.line), at + ".moment_Am2",
                   "expected [east, north, up] in A·m²");
      ok = false;
    } else {
      for (int a = 0; a < 3; ++a) b.moment_Am2[a] = (*m)[a].value<double>().value_or(0);
    }
    if (ok) out->push_back(b);
  }
}

// The keys with each section's together, in the order the sections first
// appear: an output row's keys join their section ([stream] file).
std::vector<Key<Config>> BySection(std::vector<Key<Config>> keys) {
  std::vector<std::string> order;
  for (const Key<Config>& k : keys) {
    const std::string s = formats::KeySection(k.spec.name);
    if (std::find(order.begin(), order.end(), s) == order.end()) order.push_back(s);
  }
  auto rank = [&](const Key<Config>& k) {
    return std::find(order.begin(), order.end(), formats::KeySection(k.spec.name)) -
           order.begin();
  };
  std::stable_sort(keys.begin(), keys.end(),
                   [&](const auto& a, const auto& b) { return rank(a) < rank(b); });
  return keys;
}

ConfigCheck Check(const std::string& text, const std::string& name, bool host) {
  ConfigCheck c;
  Result<toml::table> parsed = formats::ParseToml(text, name);
  if (!parsed) {
    c.problems.push_back(parsed.error());
    return c;
  }
  const toml::table& root = *parsed;
  formats::KeyReport report(name);
  ConfigKeys().Read(root, &c.config, &report);
  ReadSimTargets(root, &report, &c.config.sim_targets);
  Derive(&c.config);
  if (report.problems().empty()) CheckTogether(c.config, &report);
  if (report.problems().empty() && host) CheckHost(c.config, &report);
  c.problems = report.problems();
  return c;
}

}  // namespace

Config::Config() {
  ConfigKeys().ApplyDefaults(this);
  Derive(this);
}

const formats::KeyTable<Config>& ConfigKeys() {
  static const formats::KeyTable<Config> table = [] {
    std::vector<Key<Config>> keys = DaemonAndAdcKeys();
    for (auto* part :
         {&DeviceKeys, &TemperatureKeys, &GnssKeys, &SessionKeys, &OutputKeys})
      for (Key<Config>& k : (*part)()) keys.push_back(std::move(k));
    return formats::KeyTable<Config>(BySection(std::move(keys)), {"sim.target"});
  }();
  return table;
}

ConfigCheck CheckConfigText(const std::string& text, const std::string& name) {
  return Check(text, name, false);
}

ConfigCheck CheckConfig(const std::string& path) {
  Result<std::string> text = formats::ReadFile(path);
  if (!text) {
    ConfigCheck c;
    c.problems.push_back(text.error());
    return c;
  }
  return Check(*text, path, true);
}

Result<Config> LoadConfig(const std::string& path) {
  ConfigCheck c = CheckConfig(path);
  if (!c.ok()) {
    std::string all;
    for (const std::string& p : c.problems) all += (all.empty() ? "" : "\n") + p;
    return Error(all);
  }
  return c.config;
}

std::vector<KeyChange> DiffConfigs(const Config& running, const Config& next) {
  std::vector<KeyChange> out;
  for (const Key<Config>& k : ConfigKeys().keys()) {
    const KeyValue a = k.get(running), b = k.get(next);
    if (a == b) continue;
    KeyChange ch{k.spec.name, formats::FormatKeyValue(a), formats::FormatKeyValue(b),
                 k.spec.reload, k.spec.reload == Reload::kRestart};
    // The simulated platform is a server the daemon started: its address is fixed.
    if (k.spec.name == "platform.endpoint" &&
        (drivers::IsSimulated(drivers::Kind::kPlatform, running.platform_driver) ||
         drivers::IsSimulated(drivers::Kind::kPlatform, next.platform_driver))) {
      ch.reload = Reload::kRestart;
      ch.needs_restart = true;
    }
    out.push_back(std::move(ch));
  }
  return out;
}

Result<CombinedSession> ReadCombinedSession(const std::string& state_dir,
                                            const std::string& id) {
  const fs::path csv = fs::path(state_dir) / "sessions" / id / "postures.csv";
  std::error_code ec;
  if (!fs::is_regular_file(csv, ec))
    return Error("session '" + id + "' has no postures: " + csv.string() +
                 " does not exist");
  CombinedSession out;
  Result<std::string> text = formats::ReadFile(csv.string());
  if (!text) return Error("session '" + id + "': " + text.error());
  out.text = std::move(*text);
  Result<formats::PostureFile> f = formats::ParsePostureCsv(out.text, csv.string());
  if (!f) return Error("session '" + id + "': " + f.error());
  out.postures = std::move(f->postures);
  return out;
}

void TakeSections(const Config& from, std::span<const std::string_view> sections,
                  Config* to) {
  for (const Key<Config>& k : ConfigKeys().keys()) {
    const std::string s = formats::KeySection(k.spec.name);
    if (std::find(sections.begin(), sections.end(), s) != sections.end())
      k.set(to, k.get(from));
  }
  Derive(to);
}

bool Reopens(const std::vector<KeyChange>& changes, const std::string& section) {
  for (const KeyChange& c : changes) {
    const std::string s = formats::KeySection(c.key);
    if (c.reload == Reload::kReopen &&
        (s == section || (section == "adc" && (s == "geometry" || s == "temperature"))))
      return true;
  }
  return false;
}

}  // namespace tensorcal::daemon
