// The daemon's configuration: one TOML file (/etc/tensorcal/tensorcal.toml).
// Every key is declared once, in ConfigKeys() (name, type, range, default,
// comment, what a reload does with it); the reader, --check-config, the
// defaults of Config{} and the reload comparison all come from there, and a
// test holds config/tensorcal.toml to it. Every problem is reported, each with
// the file, line and key; unknown keys are problems too, so a typo never
// silently falls back to a default.
//
//   Result<Config> c = LoadConfig("/etc/tensorcal/tensorcal.toml");
//   // or, to list every problem (tensorcald --check-config):
//   ConfigCheck check = CheckConfig(path);   // check.problems, check.config
//   for (const KeyChange& k : DiffConfigs(running, check.config)) …
#pragma once

#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "calib/calibrate.h"
#include "common/result.h"
#include "daemon/rig.h"
#include "daemon/sink_table.h"
#include "drivers/adc/adc.h"
#include "drivers/gnss/gnss.h"
#include "drivers/platform/platform.h"
#include "drivers/tmi/modbus_tmi.h"
#include "drivers/tmi/tmi.h"
#include "formats/key_table.h"
#include "locate/locate.h"
#include "sim/survey_world.h"

namespace tensorcal::daemon {

// The defaults below are those of ConfigKeys(), which the constructor applies;
// the initialisers only matter for members that are no key.
struct Config {
  Config();
  // [daemon]
  std::string state_dir = "/var/lib/tensorcal";
  std::string log_level = "info";  // trace, debug, info, warn, error
  // [adc]
  std::string adc_driver = "usb";  // usb | sim | replay
  drivers::adc::AdcOptions adc;
  std::string replay_capture;           // [adc] capture, for driver = "replay"
  RigConfig rig;                        // channel map, scales, range, rate, baseline
  std::string layout = "planar-cross";  // [geometry]
  double height_m = 0.4;                // [geometry]: rig.height_m, the sensors' height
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
  double sim_platform_silent_for_s = -1;              // -1: for good
  double sim_tmi_garbage = 0;                         // [tmi]
  // [sampler]
  double window_s = 2.0;     // averaging window per posture
  double still_sd_nT = 3.0;  // stillness threshold (per axis)
  double still_hold_s = 0.5;
  double move_timeout_s = 60;
  int max_retries = 2;    // of a posture before it is dropped
  double outage_s = 120;  // a platform that fails is tried again this long
  // [calibration]
  std::string session;              // a name that has not run yet starts a session
  std::string plan = "experiment";  // experiment | paper | sweeps | random:N
  // Earlier sessions whose postures (STATE_DIR/sessions/ID/postures.csv) this
  // session's calibration fits together with its own.
  std::vector<std::string> combine;
  calib::CalibrationOptions calibration;
  // [stream]
  std::string listen = "127.0.0.1:4850";
  double output_rate_hz = 10;
  int client_queue = 1024;      // lines held per client before it loses frames
  int max_clients = 64;         // stream clients at once; one more is refused
  int accept_backoff_ms = 500;  // out of file descriptors: stop accepting this long
  // A file holding the token that {"cmd":"start_session","token":…} must carry
  // (one line, mode 0600); "" : the stream takes no control command.
  std::string control_token_file;
  // The outputs' options, one per row of daemon/sink_table.h, each read by its
  // own keys: [stream] file (daemon/file_sink.h), [netcdf], [mqtt]
  // (daemon/sinks/). Get<MqttOptions>("mqtt") and so on.
  SinkOptionsSet sinks = SinkOptionsSet::Defaults();
  // [temperature] (docs/daemon.md#the-heads-temperatures): read into rig.temperature by
  // the reader, which keeps the lists as written here for the reload comparison.
  std::string temperature_source = "none";  // none | adc
  std::vector<int64_t> temperature_channels;
  std::vector<double> temperature_c_per_v, temperature_offset_C;
  // [gnss] (docs/protocols.md#gnss-receiver, drivers/gnss/gnss.h): the receiver whose
  // fixes give every TENSOR frame its position.
  std::string gnss_driver = "none";  // gpsd | sim | replay | none
  drivers::gnss::GpsdOptions gnss_gpsd;
  drivers::gnss::SimGnssOptions gnss_sim;
  double gnss_stale_s = 2;             // a frame further than this from its fix is stale
  double gnss_heading_offset_deg = 0;  // the rig's x axis from the course over ground
  // [[sim.target]]: the buried dipoles of the simulated survey (sim/survey_world.h),
  // which the simulated card sees when [gnss] driver = "sim". Read beside the key
  // table (an array of tables), each entry's keys checked with its line.
  std::vector<sim::BuriedTarget> sim_targets;
  // [adc] sim_scenario: a scenario TOML the simulated card follows ("" : the paper's).
  std::string sim_scenario;
  // [targets] (locate/, docs/targets.md); baseline_m and noise_nT are the rig's
  // and the calibration's, set when the chain starts.
  bool targets_enabled = false;
  locate::Options targets;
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

// Every key of the daemon's file, in the order of config/tensorcal.toml.
const formats::KeyTable<Config>& ConfigKeys();

// Reads and checks the text alone (types, ranges, keys that depend on each
// other); names nothing outside the text.
ConfigCheck CheckConfigText(const std::string& text, const std::string& name);
// CheckConfigText of the file, then what would fail only at start: the listen
// address and the simulated platform's can be bound, the state folder can be
// written or created.
ConfigCheck CheckConfig(const std::string& path);
Result<Config> LoadConfig(const std::string& path);

// One key whose value differs between two configs.
struct KeyChange {
  std::string key;       // "tmi.field_register"
  std::string from, to;  // as TOML literals
  formats::Reload reload = formats::Reload::kRestart;
  bool needs_restart = true;  // a reload cannot apply it
};
// Every key that differs between the running config and the one reloaded,
// in table order.
std::vector<KeyChange> DiffConfigs(const Config& running, const Config& next);
// The settings a reopened device runs with: every key of its sections, copied
// from `from` through the key table, and what they imply (the one list of them,
// for the device set and the daemon's running config alike).
inline constexpr std::string_view kAdcSections[] = {"adc", "geometry", "temperature"};
inline constexpr std::string_view kTmiSections[] = {"tmi"};
inline constexpr std::string_view kGnssSections[] = {"gnss"};
void TakeSections(const Config& from, std::span<const std::string_view> sections,
                  Config* to);
// The postures of an earlier session that [calibration] combine names: its
// STATE_DIR/sessions/ID/postures.csv (its text, for the digest, and what it
// holds), or why it cannot be read.
struct CombinedSession {
  std::string text;
  calib::PostureSet postures;
};
Result<CombinedSession> ReadCombinedSession(const std::string& state_dir,
                                            const std::string& id);
// True when one of the changes is in `section` ("adc", "tmi", …) and reopens it.
bool Reopens(const std::vector<KeyChange>& changes, const std::string& section);

}  // namespace tensorcal::daemon
