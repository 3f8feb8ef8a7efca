// The daemon's configuration: one TOML file (/etc/tensorcal/tensorcal.toml).
// Every problem is reported, each with the file, line and key; unknown keys are
// problems too, so a typo never silently falls back to a default.
//
//   Result<Config> c = LoadConfig("/etc/tensorcal/tensorcal.toml");
//   // or, to list every problem (tensorcald --check-config):
//   ConfigCheck check = CheckConfig(path);   // check.problems, check.config
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "calib/calibrate.h"
#include "common/result.h"
#include "daemon/rig.h"
#include "drivers/adc/adc.h"
#include "drivers/platform/platform.h"
#include "drivers/tmi/modbus_tmi.h"
#include "drivers/tmi/tmi.h"

namespace tensorcal::daemon {

struct Config {
  // [daemon]
  std::string state_dir = "/var/lib/tensorcal";
  std::string log_level = "info";  // trace, debug, info, warn, error
  // [adc]
  std::string adc_driver = "usb";  // usb | sim | replay
  drivers::adc::AdcOptions adc;
  std::string replay_capture;  // [adc] capture, for driver = "replay"
  RigConfig rig;               // channel map, scales, range, rate, baseline
  // [platform]
  std::string platform_driver = "sim";  // modbus | sim | manual | replay
  drivers::platform::PlatformOptions platform;
  // [tmi]
  std::string tmi_driver = "sim";  // serial | modbus | sim | replay
  drivers::tmi::SerialOptions tmi_serial;
  drivers::tmi::ModbusTmiOptions tmi_modbus;
  // Fault injection into the simulated devices (tests, demonstrations).
  double sim_unplug_at_s = -1, sim_unplug_for_s = 1;  // [adc]
  double sim_platform_silent_after_s = -1;            // [platform]
  double sim_tmi_garbage = 0;                         // [tmi]
  // [sampler]
  double window_s = 2.0;     // averaging window per posture
  double still_sd_nT = 3.0;  // stillness threshold (per axis)
  double still_hold_s = 0.5;
  double move_timeout_s = 60;
  int max_retries = 2;  // of a posture before it is dropped
  // [calibration]
  std::string session;              // a name that has not run yet starts a session
  std::string plan = "experiment";  // experiment | paper | sweeps | random:N
  calib::CalibrationOptions calibration;
  // [stream]
  std::string listen = "127.0.0.1:4850";
  double output_rate_hz = 10;
  int client_queue = 1024;             // lines held per client before it loses frames
  std::string stream_file;             // a file sink of the same lines ("" : none)
  double stream_file_rotate_mb = 256;  // renamed to FILE.<UTC> beyond this
  // [capture]
  bool capture = true;
  double capture_rotate_mb = 512;
  double capture_rotate_h = 6;
};

struct ConfigCheck {
  Config config;
  std::vector<std::string> problems;  // "file:line: key: what is wrong"
  bool ok() const { return problems.empty(); }
};

ConfigCheck CheckConfigText(const std::string& text, const std::string& name);
ConfigCheck CheckConfig(const std::string& path);
Result<Config> LoadConfig(const std::string& path);

}  // namespace tensorcal::daemon
