// The daemon's configuration: one key table gives the reader, the defaults and
// the documented file; every problem of a bad config is refused by
// `tensorcald --check-config` with its file, line and key.
#include "daemon/config.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <map>

#include "formats/quality_gates_toml.h"
#include "tests/cli_runner.h"
#include "tests/key_values.h"
#include "tests/session_files.h"
#include "tests/temp_dir.h"

namespace tensorcal::daemon {
namespace {

using ::testing::HasSubstr;
using ::testing::UnorderedElementsAre;

const std::string kConfig = TENSORCAL_SOURCE_DIR "/config";

TEST(Config, TheExamplesAreValid) {
  for (const char* f : {"/tensorcal.toml", "/sim-rig.toml", "/sim-rig-demo.toml"}) {
    const ConfigCheck c = CheckConfig(kConfig + f);
    EXPECT_TRUE(c.ok()) << f << ": " << (c.problems.empty() ? "" : c.problems[0]);
  }
  const Config c = CheckConfig(kConfig + "/tensorcal.toml").config;
  EXPECT_EQ(c.adc_driver, "usb");
  EXPECT_EQ(c.adc.vid, 0x3063);
  EXPECT_EQ(c.rig.channel_of[11], 11);
  EXPECT_EQ(c.platform.endpoint, "tcp://192.168.1.20:502");
  EXPECT_EQ(c.tmi_serial.parser.min_quality, 50);
  EXPECT_EQ(c.calibration.method, calib::Method::kJoint);
  EXPECT_EQ(c.listen, "127.0.0.1:4850");
}

// config/tensorcal.toml shows every key of the table at the table's default,
// and Config{} holds the same values: one source for defaults.
TEST(Config, TheDocumentedFileShowsEveryKeyAtItsDefault) {
  const toml::table doc = toml::parse_file(kConfig + "/tensorcal.toml");
  const Config code;
  for (const formats::Key<Config>& k : ConfigKeys().keys()) {
    const toml::node* n = doc.at_path(k.spec.name).node();
    ASSERT_NE(n, nullptr) << k.spec.name << " is not documented";
    auto v = formats::ParseKeyValue(k.spec, *n);
    ASSERT_TRUE(std::holds_alternative<formats::KeyValue>(v)) << k.spec.name;
    EXPECT_EQ(formats::FormatKeyValue(std::get<formats::KeyValue>(v)),
              formats::FormatKeyValue(k.spec.def))
        << k.spec.name << ": the file and the table disagree";
    EXPECT_EQ(formats::FormatKeyValue(k.get(code)), formats::FormatKeyValue(k.spec.def))
        << k.spec.name << ": Config{} and the table disagree";
  }
  EXPECT_GE(ConfigKeys().keys().size(), 65u);  // the table is whole
}

// A field rig has real devices: a config that names no platform or
// magnetometer does not quietly run simulated ones.
TEST(Config, WithoutPlatformOrMagnetometerTheDevicesAreRealOnes) {
  const Config c = CheckConfigText("[adc]\ndriver = \"sim\"\n", "x.toml").config;
  EXPECT_EQ(c.platform_driver, "modbus");
  EXPECT_EQ(c.tmi_driver, "serial");
  EXPECT_EQ(c.adc.last_channel, 11);
  EXPECT_EQ(c.rig.last_channel, 11);
}

TEST(Config, EveryProblemIsReportedWithItsLineAndKey) {
  const char* text = R"([adc]
driver = "firewire"
rate_hz = "fast"
vid = "xyz"

[stream]
listen = "4850"
colour = "blue"

[tmi]
format = "nmea"

[calibration.quality]
max_tmi_rmse_nT = -1

[weather]
sunny = true
)";
  const ConfigCheck c = CheckConfigText(text, "rig.toml");
  EXPECT_THAT(
      c.problems,
      UnorderedElementsAre(
          HasSubstr("rig.toml:16: weather: unknown section"),
          HasSubstr("rig.toml:2: adc.driver: unknown driver 'firewire' for the "
                    "adc (known: usb, sim, replay)"),
          HasSubstr("rig.toml:4: adc.vid: expected 4 hex digits"),
          HasSubstr("rig.toml:3: adc.rate_hz: expected a whole number"),
          HasSubstr("rig.toml:11: tmi.format: expected gsm19, g882 or regex"),
          HasSubstr(
              "rig.toml:14: calibration.quality.max_tmi_rmse_nT: expected a number > 0"),
          HasSubstr("rig.toml:8: stream.colour: unknown key"),
          HasSubstr("rig.toml:7: stream.listen: expected ADDRESS:PORT")));
}

TEST(Config, SyntaxErrorsAndMissingFilesAreNamed) {
  ConfigCheck c = CheckConfigText("[adc\nrate_hz = 1\n", "x.toml");
  ASSERT_EQ(c.problems.size(), 1u);
  EXPECT_THAT(c.problems[0], HasSubstr("x.toml:1: "));
  c = CheckConfig("/nonexistent/tensorcal.toml");
  ASSERT_EQ(c.problems.size(), 1u);
  EXPECT_THAT(c.problems[0], HasSubstr("/nonexistent/tensorcal.toml: cannot open"));
  const Result<Config> r = LoadConfig("/nonexistent/tensorcal.toml");
  EXPECT_FALSE(r);
}

TEST(Config, AReplayCardNeedsItsCapture) {
  const ConfigCheck c = CheckConfigText(
      "[adc]\ndriver = \"replay\"\n[tmi]\ndriver = \"sim\"\n[platform]\ndriver = "
      "\"sim\"\n"
      "endpoint = \"tcp://127.0.0.1:0\"\n",
      "r.toml");
  ASSERT_EQ(c.problems.size(), 1u);
  EXPECT_THAT(c.problems[0],
              HasSubstr("adc.capture: driver replay needs the capture file to play"));
}

// A valid simulated rig, section by section; a case replaces or adds one key.
class CheckConfigTest : public ::testing::Test {
 protected:
  // Writes the rig with `section.key = value`.
  void Write(const std::string& key, const std::string& value) {
    std::map<std::string, std::map<std::string, std::string>> rig = {
        {"daemon", {{"state_dir", "\"" + (tmp_.path() / "state").string() + "\""}}},
        {"adc", {{"driver", "\"sim\""}, {"rate_hz", "200"}}},
        {"platform", {{"driver", "\"sim\""}, {"endpoint", "\"tcp://127.0.0.1:0\""}}},
        {"tmi", {{"driver", "\"sim\""}}},
        {"stream", {{"listen", "\"127.0.0.1:0\""}}},
        {"calibration", {{"plan", "\"random:20\""}}},
    };
    const std::string section = formats::KeySection(key);
    if (!key.empty()) rig[section][formats::KeyLeaf(key)] = value;
    std::ofstream f(tmp_.path() / "rig.toml");
    for (const auto& [s, keys] : rig) {
      f << "[" << s << "]\n";
      for (const auto& [k, v] : keys) f << k << " = " << v << "\n";
    }
  }
  // The line of key in the file written, else of its table's header.
  int LineOf(const std::string& key) const {
    std::ifstream f(tmp_.path() / "rig.toml");
    std::string line, section;
    int n = 0, header = 0;
    while (std::getline(f, line)) {
      ++n;
      if (line.rfind('[', 0) == 0) {
        section = line.substr(1, line.size() - 2);
        if (section == formats::KeySection(key)) header = n;
      } else if (section == formats::KeySection(key) &&
                 line.rfind(formats::KeyLeaf(key) + " = ", 0) == 0) {
        return n;
      }
    }
    return header;
  }
  // `key = value` refused by --check-config, naming `named` (else `key`) at its line.
  struct Case {
    const char* key;
    std::string value;
    const char* why;
    const char* named = nullptr;  // the key the problem names, when not `key`
  };
  void ExpectRefused(const Case& c) {
    SCOPED_TRACE(std::string(c.key) + " = " + c.value);
    Write(c.key, c.value);
    const testing::CommandResult r = Check();
    EXPECT_EQ(r.code, 1);
    const std::string named = c.named ? c.named : c.key;
    EXPECT_THAT(r.err, HasSubstr("rig.toml:" + std::to_string(LineOf(named)) + ": " +
                                 named + ": "))
        << r.err;
    EXPECT_THAT(r.err, HasSubstr(c.why)) << r.err;
  }
  testing::CommandResult Check() {
    return testing::RunCommand(
        std::string("'") + TENSORCALD + "' --check-config rig.toml", tmp_.path());
  }
  testing::TempDir tmp_{"config"};
};

TEST_F(CheckConfigTest, TheBaseRigIsValid) {
  Write("", "");
  const testing::CommandResult r = Check();
  EXPECT_EQ(r.code, 0) << r.err;
}

// Values that would otherwise be accepted, or found only at start without
// file:line: each is refused by --check-config with the line and the key.
TEST_F(CheckConfigTest, EveryInvalidValueIsRefusedWithItsLineAndKey) {
  const Case cases[] = {
      {"adc.rate_hz", "4294967496", "expected a whole number in 1..250000"},
      {"adc.rate_hz", "-200", "expected a whole number in 1..250000"},
      {"adc.transfers", "4294967297", "expected a whole number in 1..64"},
      {"capture.enabled", "1", "expected true or false"},
      {"adc.channel_of", "[0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0]", "12 different channels"},
      {"adc.channel_of", "[0, 1, 2]", "expected 12 whole numbers, not 3"},
      {"adc.nt_per_v", "-1", "expected a number > 0"},
      {"sampler.still_hold_s", "-5", "expected a number in 0..3600"},
      {"sampler.window_s", "-1", "expected a number > 0"},
      {"sampler.move_timeout_s", "0", "expected a number > 0"},
      {"stream.listen", "\"127.0.0.1:106536\"", "port 0..65535"},
      {"stream.listen", "\":abc\"", "numeric IPv4 address"},
      {"stream.listen", "\"127.0.0.1:abc\"", "port 0..65535"},
      {"stream.listen", "\"localhost:4850\"", "numeric IPv4 address"},
      {"stream.listen", "\"192.0.2.1:4850\"", "cannot listen on 192.0.2.1"},
      {"stream.output_rate_hz", "500", "must be ≤ adc.rate_hz (200)"},
      {"stream.client_queue", "4", "expected a whole number in 16..1048576"},
      {"platform.endpoint", "\"tcp://127.0.0.1:99999\"", "port 0..65535"},
      {"platform.endpoint", "\"tcp://127.0.0.1:abc\"", "port 0..65535"},
      {"platform.endpoint", "\"tcp://192.0.2.1:0\"",
       "the simulated platform: cannot listen"},
      {"platform.endpoint", "\"serial:/dev/ttyS0\"", "expected tcp://HOST:PORT or rtu:"},
      {"platform.unit_id", "300", "expected a whole number in 0..247"},
      {"daemon.state_dir", "\"\"", "expected a folder"},
      {"daemon.state_dir", "\"/proc/tensorcal\"", "cannot create it in /proc"},
      {"daemon.state_dir", "\"/proc\"", "cannot write in /proc"},
      {"daemon.state_dir", "\"/etc/hostname/state\"", "/etc/hostname is not a folder"},
      {"calibration.plan", "\"random:12abc\"", "random:N (N in 10..10000)"},
      {"calibration.plan", "\"random:99999999999\"", "random:N (N in 10..10000)"},
      {"calibration.plan", "\"random:5\"", "random:N (N in 10..10000)"},
      {"calibration.session", "\"../x\"", "no '/'"},
      {"tmi.parity", "\"X\"", "expected N, E or O"},
      {"tmi.format", "\"regex\"\nregex = \"(?<field>[0-9\"", "regex at offset",
       "tmi.regex"},
      {"tmi.format", "\"regex\"", "needs a regex", "tmi.regex"},
      {"tmi.baud", "12345", "not a standard rate"},
      {"tmi.sim_garbage", "2", "expected a number in 0..1"},
      {"tmi.driver", "\"modbus\"\nendpoint = \"tcp://127.0.0.1:99999\"", "port 0..65535",
       "tmi.endpoint"},
      {"tmi.field_register", "99999", "expected a whole number in 0..65534"},
      {"calibration.method", "\"magic\"", "expected joint, artificial, vector"},
      {"calibration.quality.min_coverage", "2", "expected a number in 0..0.3333333333"},
      {"geometry.layout", "\"cross\"", "expected planar-cross"},
  };
  for (const Case& c : cases) ExpectRefused(c);
}

// The gates of `tensorcal calibrate --gates` come from the same declarations.
TEST(Gates, TheGatesFileIsReadThroughTheSameKeys) {
  Result<calib::QualityGates> g = formats::ReadGatesToml(kConfig + "/gates.toml");
  ASSERT_TRUE(g) << g.error();
  const calib::QualityGates d;
  EXPECT_EQ(g->max_tmi_rmse_nT, d.max_tmi_rmse_nT);
  EXPECT_EQ(g->max_outlier_fraction, d.max_outlier_fraction);
  g = formats::ParseGatesToml("[quality]\nmin_scale = \"big\"\n", "g.toml");
  ASSERT_FALSE(g);
  EXPECT_THAT(g.error(), HasSubstr("g.toml:2: quality.min_scale: expected a number"));
  g = formats::ParseGatesToml("[quality]\nmin_scael = 1\n", "g.toml");
  ASSERT_FALSE(g);
  EXPECT_THAT(g.error(), HasSubstr("g.toml:2: quality.min_scael: unknown key"));
}

// Every key can be changed alone, and the comparison a reload uses names it
// (and only it): no key is left out of what reload compares.
TEST(Config, DiffConfigsNamesEveryKeyThatChanged) {
  const Config base;
  for (const formats::Key<Config>& k : ConfigKeys().keys()) {
    if (k.spec.name == "geometry.layout") continue;  // one value only
    Config next = base;
    formats::KeyValue v = testing::Nudged(k.spec, k.get(base));
    if (k.spec.name == "adc.vid" || k.spec.name == "adc.pid") v = std::string("abcd");
    if (k.spec.name == "adc.driver" || k.spec.name == "platform.driver" ||
        k.spec.name == "tmi.driver")
      v = std::string("replay");
    k.set(&next, v);
    const std::vector<KeyChange> d = DiffConfigs(base, next);
    ASSERT_EQ(d.size(), 1u) << k.spec.name;
    EXPECT_EQ(d[0].key, k.spec.name);
    EXPECT_EQ(d[0].to, formats::FormatKeyValue(v));
    EXPECT_EQ(d[0].needs_restart, k.spec.reload == formats::Reload::kRestart);
  }
}

// [temperature] values that cannot work, each refused with its line and
// key (the channels on the card, apart from the sensors', one scale per channel).
TEST_F(CheckConfigTest, BadTemperatureValuesAreRefusedWithTheirLineAndKey) {
  const Case cases[] = {
      {"temperature.source", "\"tmi\"", "expected none or adc"},
      {"temperature.channels", "[12, 12]", "expected different channels"},
      {"temperature.channels", "[12, 13, 14, 15, 11]", "expected 1 to 4 channels"},
      {"temperature.channels", "[16]", "expected a whole number in 0..15"},
      {"temperature.smooth_s", "-1", "expected a number in 0..3600"},
      {"temperature.margin_C", "-2", "expected a number"},
      {"temperature.c_per_v", "[]", "expected 1 to 4 numbers"},
      // The card reads channels 0..11 unless adc.last_channel says more.
      {"temperature.source", "\"adc\"",
       "temperature channel 12 is outside the card's 0..11", "temperature.channels"},
      {"temperature.source", "\"adc\"\nchannels = [5]", "channel 5 carries a sensor axis",
       "temperature.channels"},
      {"temperature.source", "\"adc\"\nchannels = [12]\nc_per_v = [100, 90]",
       "expected one number, or one per channel", "temperature.c_per_v"},
      {"adc.sim_scenario", "\"no-such-scenario.toml\"", "no-such-scenario.toml"},
  };
  for (const Case& c : cases) ExpectRefused(c);
}

// [calibration] combine names earlier sessions of the state folder;
// one that is not there, or whose postures do not read, is refused with the
// key's line, and so are names that cannot be sessions.
TEST_F(CheckConfigTest, CombineNamesEarlierSessionsThatCanBeRead) {
  const std::filesystem::path sessions = tmp_.path() / "state" / "sessions";
  std::filesystem::create_directories(sessions / "morning");
  std::filesystem::create_directories(sessions / "broken");
  std::ofstream(sessions / "broken" / "postures.csv") << "posture,tmi\n1,x\n";
  const Case cases[] = {
      {"calibration.combine", "[\"noon\"]", "session 'noon' has no postures"},
      {"calibration.combine", "[\"morning\"]", "session 'morning' has no postures"},
      {"calibration.combine", "[\"broken\"]", "session 'broken': "},
      {"calibration.combine", "\"morning\"", "expected a list of strings"},
      {"calibration.combine", "[\"../x\"]", "no '/'"},
      {"calibration.combine", "[\"a\", \"a\"]", "named twice"},
      {"calibration.combine", "[\"x\"]\nsession = \"x\"", "names the session itself"},
  };
  for (const Case& c : cases) ExpectRefused(c);
  // A session whose postures read is accepted.
  testing::WriteEarlierSession(tmp_.path() / "state", "morning");
  Write("calibration.combine", "[\"morning\"]");
  const testing::CommandResult r = Check();
  EXPECT_EQ(r.code, 0) << r.err;
}

}  // namespace
}  // namespace tensorcal::daemon
