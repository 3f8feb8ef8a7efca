// Operator tools for the rig's devices: what a technician runs on a new rig.
#include "cli/device_tools.h"

#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <iostream>
#include <optional>
#include <sstream>
#include <thread>

#include "capture/replay.h"
#include "drivers/adc/adc.h"
#include "drivers/adc/protocol.h"
#include "drivers/adc/sim_adc.h"
#include "drivers/platform/platform.h"
#include "drivers/platform/sim_platform.h"
#include "drivers/registry.h"
#include "drivers/tmi/sim_tmi.h"
#include "drivers/tmi/tmi.h"

namespace tensorcal::cli {
namespace {

namespace drivers = tensorcal::drivers;
namespace tmi = tensorcal::drivers::tmi;
namespace platform = tensorcal::drivers::platform;

// Exit codes: 0 readings seen, 1 device missing/busy/misconfigured, 2 the device
// answers nothing or only garbage.
constexpr int kDeviceError = 1;
constexpr int kNoData = 2;

volatile std::sig_atomic_t g_stop = 0;
void OnSignal(int) { g_stop = 1; }

struct TmiArgs {
  std::string driver = "serial", device, endpoint, capture, format = "gsm19", regex,
              parity = "N";
  int baud = 115200, min_quality = 0, count = 0;
  double seconds = 3;
} g_tmi;
CLI::App* g_tmi_cmd = nullptr;

struct SimTmiArgs {
  double rate = 2, field = 55000, garbage = 0, seconds = 0, drift = 0, noise = 0.02,
         dropouts = 0;
  std::string format = "gsm19";
  bool pty = false;
} g_sim;
CLI::App* g_sim_cmd = nullptr;

// The card's defaults are AdcOptions' (drivers/adc/adc.h), as the daemon's.
const drivers::adc::AdcOptions kAdcDefaults;
struct AdcArgs {
  std::string driver = "usb", vid = drivers::adc::UsbIdText(kAdcDefaults.vid),
              pid = drivers::adc::UsbIdText(kAdcDefaults.pid), serial, capture;
  int first = kAdcDefaults.first_channel, last = kAdcDefaults.last_channel;
  double range = kAdcDefaults.range_v, seconds = 2;
  unsigned rate = kAdcDefaults.rate_hz;
} g_adc;
CLI::App* g_adc_cmd = nullptr;

namespace adc = tensorcal::drivers::adc;

// What RunAdc saw on each channel.
struct ChannelStats {
  explicit ChannelStats(int ch) : sum(ch, 0), sq(ch, 0), lo(ch, 65535), hi(ch, 0) {}
  void Add(const adc::AdcBlock& b, const adc::AdcOptions& o) {
    const int ch = static_cast<int>(sum.size());
    for (size_t k = 0; k < b.frames(); ++k) {
      for (int c = 0; c < ch && c < b.channels; ++c) {
        const uint16_t code = b.codes[k * b.channels + c];
        const double v = adc::protocol::CodeToVolts(code, o.range_v);
        sum[c] += v;
        sq[c] += v * v;
        lo[c] = std::min(lo[c], code);
        hi[c] = std::max(hi[c], code);
      }
    }
    frames += b.frames();
  }
  std::vector<double> sum, sq;
  std::vector<uint16_t> lo, hi;
  uint64_t frames = 0;
};

std::optional<adc::AdcOptions> AdcOptionsOfArgs() {
  adc::AdcOptions o;
  o.vid = static_cast<uint16_t>(std::stoul(g_adc.vid, nullptr, 16));
  o.pid = static_cast<uint16_t>(std::stoul(g_adc.pid, nullptr, 16));
  o.serial = g_adc.serial;
  o.first_channel = g_adc.first;
  o.last_channel = g_adc.last;
  o.range_v = g_adc.range;
  o.rate_hz = g_adc.rate;
  std::string why;
  if (!o.IsValid(&why)) {
    std::cerr << "tensorcal adc: misconfigured: " << why << "\n";
    return std::nullopt;
  }
  return o;
}

// Prints each channel's level; false when every channel sits at a rail.
bool PrintChannels(const ChannelStats& st, const adc::AdcOptions& o) {
  bool all_railed = true;
  for (int c = 0; c < static_cast<int>(st.sum.size()); ++c) {
    const double mean = st.sum[c] / st.frames;
    const double sd = std::sqrt(std::max(0.0, st.sq[c] / st.frames - mean * mean));
    std::printf("  ch%-2d %+9.5f V  sd %8.3f mV  codes %5u..%5u\n", o.first_channel + c,
                mean, 1000 * sd, st.lo[c], st.hi[c]);
    all_railed = all_railed && ((st.lo[c] == 0 && st.hi[c] == 0) ||
                                (st.lo[c] == 65535 && st.hi[c] == 65535));
  }
  return !all_railed;
}

int RunAdc() {
  const std::optional<adc::AdcOptions> o = AdcOptionsOfArgs();
  if (!o) return kDeviceError;
  drivers::AdcSettings settings;
  settings.adc = *o;
  settings.sim.adc = *o;
  settings.playback = tensorcal::capture::CapturePlayback(g_adc.capture);
  auto dev = drivers::Open<drivers::Kind::kAdc>(g_adc.driver, settings);
  tensorcal::Status s = dev ? (*dev)->Start() : tensorcal::Status(Error(dev.error()));
  if (!s) {
    std::cerr << "tensorcal adc: " << s.error() << "\n";
    return kDeviceError;
  }
  std::signal(SIGINT, OnSignal);
  ChannelStats st(o->channels());
  std::vector<adc::AdcBlock> blocks;
  std::vector<adc::AdcEvent> events;
  const auto t0 = std::chrono::steady_clock::now();
  const auto end = t0 + std::chrono::duration<double>(g_adc.seconds);
  while (!g_stop && std::chrono::steady_clock::now() < end) {
    blocks.clear();
    if (s = (*dev)->Poll(20, &blocks, &events); !s) {
      std::cerr << "tensorcal adc: " << s.error() << "\n";
      return kDeviceError;
    }
    for (const adc::AdcBlock& b : blocks) st.Add(b, *o);
  }
  if (s = (*dev)->Stop(); !s)  // the figures below still hold
    std::cerr << "tensorcal adc: " << s.error() << "\n";
  const double span =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  for (const adc::AdcEvent& e : events) std::printf("event: %s\n", e.detail.c_str());
  const std::string name = (*dev)->name();
  std::printf("%s: %llu frames in %.2f s (%.1f frames/s, configured %u)\n", name.c_str(),
              (unsigned long long)st.frames, span, st.frames / std::max(span, 1e-9),
              o->rate_hz);
  if (st.frames == 0) {
    std::cerr << "tensorcal adc: " << name << " sent no frames in " << g_adc.seconds
              << " s\n";
    return kNoData;
  }
  if (!PrintChannels(st, *o)) {
    std::cerr << "tensorcal adc: " << name
              << " is answering garbage: every channel is stuck at "
              << "a rail (unpowered sensors, or a wrong range)\n";
    return kNoData;
  }
  return 0;
}

struct PlatformArgs {
  std::string driver = "modbus", endpoint, move, capture;
  bool home = false;
  double timeout = 30;
  int unit = 1;
} g_plat;
CLI::App* g_plat_cmd = nullptr;

struct SimPlatformArgs {
  std::string listen = "tcp://127.0.0.1:1502", rtu;
  double rate = 30, settle = 0.3, seconds = 0;
} g_simplat;
CLI::App* g_simplat_cmd = nullptr;

void PrintState(const platform::PlatformState& s) {
  std::printf("roll %9.3f°  pitch %9.3f°  yaw %9.3f°  %s%s%s%s  fault code %u\n",
              s.attitude_deg.x(), s.attitude_deg.y(), s.attitude_deg.z(),
              s.moving ? "moving " : "", s.in_position ? "in-position " : "",
              s.fault ? "FAULT " : "", s.homed ? "homed" : "", s.fault_code);
}

int RunPlatform() {
  drivers::PlatformSettings settings;
  settings.platform.endpoint = g_plat.endpoint;
  settings.platform.map.unit_id = g_plat.unit;
  settings.playback = tensorcal::capture::CapturePlayback(g_plat.capture);
  auto p = drivers::Open<drivers::Kind::kPlatform>(g_plat.driver, settings);
  if (!p) {
    std::cerr << "tensorcal platform: " << p.error() << "\n";
    return kDeviceError;
  }
  auto st = (*p)->Read();
  if (!st) {
    std::cerr << "tensorcal platform: " << st.error() << "\n";
    return kDeviceError;
  }
  PrintState(*st);
  tensorcal::Status s;
  if (!g_plat.move.empty()) {
    double r, q, y;
    char c1, c2;
    std::istringstream in(g_plat.move);
    if (!(in >> r >> c1 >> q >> c2 >> y) || c1 != ',' || c2 != ',') {
      std::cerr << "tensorcal platform: --move expects ROLL,PITCH,YAW in degrees\n";
      return kDeviceError;
    }
    s = (*p)->MoveTo({r, q, y});
  } else if (g_plat.home) {
    s = (*p)->Home();
  } else {
    return 0;
  }
  if (!s) {
    std::cerr << "tensorcal platform: " << s.error() << "\n";
    return kDeviceError;
  }
  st = (*p)->WaitInPosition(static_cast<int>(g_plat.timeout * 1000));
  if (!st) {
    std::cerr << "tensorcal platform: " << st.error() << "\n";
    return kDeviceError;
  }
  PrintState(*st);
  return 0;
}

int RunSimPlatform() {
  platform::SimPlatformOptions o;
  o.listen = g_simplat.rtu.empty() ? g_simplat.listen : "rtu:" + g_simplat.rtu;
  o.rate_deg_s = g_simplat.rate;
  o.settle_s = g_simplat.settle;
  auto sim = platform::SimPlatform::Create(o);
  if (!sim) {
    std::cerr << "tensorcal " << sim.error() << "\n";
    return kDeviceError;
  }
  if (g_simplat.rtu.empty()) {
    std::printf("tcp://127.0.0.1:%d\n", (*sim)->port());
  } else {
    std::printf("rtu:%s\n", g_simplat.rtu.c_str());
  }
  std::fflush(stdout);
  std::signal(SIGINT, OnSignal);
  std::signal(SIGTERM, OnSignal);
  (*sim)->Start();
  const auto end =
      std::chrono::steady_clock::now() + std::chrono::duration<double>(g_simplat.seconds);
  while (!g_stop && (g_simplat.seconds <= 0 || std::chrono::steady_clock::now() < end)) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  (*sim)->Stop();
  std::cerr << "sim-platform: served " << (*sim)->requests() << " requests\n";
  return 0;
}

std::optional<tmi::LineFormat> Format(const std::string& s) {
  return tmi::ParseLineFormat(s);
}

// The magnetometer the arguments name, through the registry; the message
// (with the tool's prefix) is on stderr when it cannot be opened.
std::unique_ptr<tmi::TmiSource> OpenTmiOfArgs() {
  drivers::TmiSettings s;
  s.serial.device = g_tmi.device;
  s.serial.baud = g_tmi.baud;
  s.serial.parity = g_tmi.parity.empty() ? 'N' : g_tmi.parity[0];
  const auto f = Format(g_tmi.format);
  if (!f) {
    std::cerr << "tensorcal tmi: unknown format '" << g_tmi.format
              << "' (gsm19, g882, regex)\n";
    return nullptr;
  }
  s.serial.parser.format = *f;
  s.serial.parser.regex = g_tmi.regex;
  s.serial.parser.min_quality = g_tmi.min_quality;
  if (*f == tmi::LineFormat::kG882) s.sim.format = *f;  // the simulator: gsm19 or g882
  s.modbus.endpoint = g_tmi.endpoint;
  s.modbus.min_quality = g_tmi.min_quality;
  s.playback = tensorcal::capture::CapturePlayback(g_tmi.capture);
  auto src = drivers::Open<drivers::Kind::kTmi>(g_tmi.driver, s);
  if (!src) {
    std::cerr << "tensorcal tmi: " << src.error() << "\n";
    return nullptr;
  }
  return std::move(*src);
}

int RunTmi() {
  std::unique_ptr<tmi::TmiSource> src = OpenTmiOfArgs();
  if (!src) return kDeviceError;
  std::signal(SIGINT, OnSignal);
  const auto t0 = std::chrono::steady_clock::now();
  const auto end = t0 + std::chrono::duration<double>(g_tmi.seconds);
  size_t shown = 0;
  std::vector<tmi::TmiReading> got;
  while (!g_stop && std::chrono::steady_clock::now() < end &&
         (g_tmi.count == 0 || shown < static_cast<size_t>(g_tmi.count))) {
    got.clear();
    if (tensorcal::Status s = src->Poll(100, &got); !s) {
      std::cerr << "tensorcal tmi: " << s.error() << "\n";
      return kDeviceError;
    }
    for (const tmi::TmiReading& r : got) {
      const double t = (r.at.mono_ns - t0.time_since_epoch().count()) / 1e9;
      std::printf("%8.3f s  %10.3f nT  quality %d\n", t, r.field_nT, r.quality);
      ++shown;
    }
    std::fflush(stdout);
  }
  const double span =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const tmi::TmiCounters& c = src->counters();
  std::printf(
      "%s: %llu lines in %.1f s: %llu readings (%.2f/s), %llu below quality %d, %llu "
      "garbage, %llu overlong\n",
      src->name().c_str(), (unsigned long long)c.lines, span,
      (unsigned long long)c.readings, c.readings / std::max(span, 1e-9),
      (unsigned long long)c.low_quality, g_tmi.min_quality, (unsigned long long)c.garbage,
      (unsigned long long)c.overlong);
  if (c.lines == 0 && c.overlong == 0) {
    std::cerr
        << "tensorcal tmi: " << src->name() << " sent nothing in " << g_tmi.seconds
        << " s: check the cable, the baud rate and that the instrument is sending\n";
    return kNoData;
  }
  if (c.readings == 0) {
    std::cerr << "tensorcal tmi: " << src->name() << " is answering garbage: no line "
              << "parsed as " << g_tmi.format
              << " (check the format and the baud rate)\n";
    return kNoData;
  }
  return 0;
}

int RunSimTmi() {
  tmi::SimTmiOptions o;
  o.rate_hz = g_sim.rate;
  const double f0 = g_sim.field, drift = g_sim.drift;
  o.field = [f0, drift](double t) { return f0 + drift * t / 3600.0; };
  o.garbage_fraction = g_sim.garbage;
  o.noise_nT = g_sim.noise;
  o.dropout_fraction = g_sim.dropouts;
  const auto f = Format(g_sim.format);
  if (!f) {
    std::cerr << "tensorcal sim-tmi: unknown format '" << g_sim.format << "'\n";
    return kDeviceError;
  }
  o.format = *f;
  auto sim = tmi::SimTmi::Create(o);
  if (!sim) {
    std::cerr << "tensorcal " << sim.error() << "\n";
    return kDeviceError;
  }
  std::printf("%s\n", (*sim)->slave_path().c_str());
  std::fflush(stdout);
  std::signal(SIGINT, OnSignal);
  std::signal(SIGTERM, OnSignal);
  (*sim)->Start();
  const auto end =
      std::chrono::steady_clock::now() + std::chrono::duration<double>(g_sim.seconds);
  while (!g_stop && (g_sim.seconds <= 0 || std::chrono::steady_clock::now() < end)) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  (*sim)->Stop();
  std::cerr << "sim-tmi: wrote " << (*sim)->lines_written() << " lines\n";
  return 0;
}

void AddAdcTool(CLI::App& app) {
  g_adc_cmd = app.add_subcommand(
      "adc", "read the ADC card: frames per second and channel levels");
  g_adc_cmd
      ->add_option("--driver", g_adc.driver, drivers::BackendNames(drivers::Kind::kAdc))
      ->capture_default_str();
  g_adc_cmd->add_option("--vid", g_adc.vid, "USB vendor id (hex)")->capture_default_str();
  g_adc_cmd->add_option("--pid", g_adc.pid, "USB product id (hex)")
      ->capture_default_str();
  g_adc_cmd->add_option("--serial", g_adc.serial, "the card's serial string");
  g_adc_cmd->add_option("--first", g_adc.first, "first channel")->capture_default_str();
  g_adc_cmd->add_option("--last", g_adc.last, "last channel")->capture_default_str();
  g_adc_cmd->add_option("--range", g_adc.range, "±10, 5 or 2.5 V")->capture_default_str();
  g_adc_cmd->add_option("--rate", g_adc.rate, "frames per second")->capture_default_str();
  g_adc_cmd->add_option("--seconds", g_adc.seconds, "how long to read")
      ->capture_default_str();
  g_adc_cmd->add_option("--capture", g_adc.capture,
                        "with --driver replay: the capture file");
}

void AddPlatformTools(CLI::App& app) {
  g_plat_cmd = app.add_subcommand("platform", "read (and move) the rotation platform");
  g_plat_cmd
      ->add_option("--driver", g_plat.driver,
                   drivers::BackendNames(drivers::Kind::kPlatform))
      ->capture_default_str();
  g_plat_cmd->add_option("--endpoint", g_plat.endpoint,
                         "modbus, sim: tcp://HOST:PORT or rtu:/dev/ttyX");
  g_plat_cmd->add_option("--capture", g_plat.capture,
                         "with --driver replay: the capture file");
  g_plat_cmd->add_option("--unit", g_plat.unit, "Modbus unit id")->capture_default_str();
  auto* mv = g_plat_cmd->add_option("--move", g_plat.move,
                                    "ROLL,PITCH,YAW (degrees): move and wait");
  g_plat_cmd->add_flag("--home", g_plat.home, "home the platform and wait")->excludes(mv);
  g_plat_cmd->add_option("--timeout", g_plat.timeout, "seconds to wait for in-position")
      ->capture_default_str();

  g_simplat_cmd =
      app.add_subcommand("sim-platform", "a simulated platform: a Modbus server");
  auto* lis =
      g_simplat_cmd
          ->add_option("--listen", g_simplat.listen, "tcp://HOST:PORT (port 0: any)")
          ->capture_default_str();
  g_simplat_cmd
      ->add_option("--rtu", g_simplat.rtu, "serve Modbus RTU on this tty instead")
      ->excludes(lis);
  g_simplat_cmd->add_option("--rate", g_simplat.rate, "axis rate, °/s")
      ->capture_default_str();
  g_simplat_cmd->add_option("--settle", g_simplat.settle, "settling time, s")
      ->capture_default_str();
  g_simplat_cmd->add_option("--seconds", g_simplat.seconds,
                            "run this long (0: until SIGTERM)");
}

void AddTmiTools(CLI::App& app) {
  g_tmi_cmd = app.add_subcommand(
      "tmi", "read the total-field magnetometer and show its readings");
  g_tmi_cmd
      ->add_option("--driver", g_tmi.driver, drivers::BackendNames(drivers::Kind::kTmi))
      ->capture_default_str();
  g_tmi_cmd->add_option("--device", g_tmi.device, "serial: the port, e.g. /dev/ttyUSB0");
  g_tmi_cmd->add_option("--endpoint", g_tmi.endpoint,
                        "modbus: tcp://HOST:PORT or rtu:/dev/ttyX");
  g_tmi_cmd->add_option("--capture", g_tmi.capture,
                        "with --driver replay: the capture file");
  g_tmi_cmd->add_option("--format", g_tmi.format, "gsm19 | g882 | regex")
      ->capture_default_str();
  g_tmi_cmd->add_option("--regex", g_tmi.regex,
                        "with --format regex: (?<field>…) (?<quality>…)");
  g_tmi_cmd->add_option("--baud", g_tmi.baud, "baud rate")->capture_default_str();
  g_tmi_cmd->add_option("--parity", g_tmi.parity, "N, E or O")->capture_default_str();
  g_tmi_cmd->add_option("--min-quality", g_tmi.min_quality,
                        "drop readings below this quality");
  g_tmi_cmd->add_option("--seconds", g_tmi.seconds, "how long to listen")
      ->capture_default_str();
  g_tmi_cmd->add_option("--count", g_tmi.count, "stop after this many readings");

  g_sim_cmd =
      app.add_subcommand("sim-tmi", "a simulated magnetometer writing into a pty");
  g_sim_cmd->add_flag("--pty", g_sim.pty,
                      "create a pty and print its slave path (the default)");
  g_sim_cmd->add_option("--rate", g_sim.rate, "readings per second")
      ->capture_default_str();
  g_sim_cmd->add_option("--field", g_sim.field, "total field, nT")->capture_default_str();
  g_sim_cmd->add_option("--format", g_sim.format, "gsm19 | g882")->capture_default_str();
  g_sim_cmd->add_option("--garbage", g_sim.garbage, "share of lines sent as noise");
  g_sim_cmd->add_option("--drift", g_sim.drift, "field drift, nT/h");
  g_sim_cmd->add_option("--noise", g_sim.noise, "Gaussian noise of each reading, nT")
      ->capture_default_str();
  g_sim_cmd->add_option("--dropouts", g_sim.dropouts, "share of readings not sent");
  g_sim_cmd->add_option("--seconds", g_sim.seconds, "run this long (0: until SIGTERM)");
}

}  // namespace

void AddDeviceTools(CLI::App& app) {
  AddAdcTool(app);
  AddPlatformTools(app);
  AddTmiTools(app);
}

int RunDeviceTools() {
  if (g_adc_cmd && *g_adc_cmd) return RunAdc();
  if (g_plat_cmd && *g_plat_cmd) return RunPlatform();
  if (g_simplat_cmd && *g_simplat_cmd) return RunSimPlatform();
  if (g_tmi_cmd && *g_tmi_cmd) return RunTmi();
  if (g_sim_cmd && *g_sim_cmd) return RunSimTmi();
  return -1;
}

}  // namespace tensorcal::cli
