// The operator tools as a technician runs them on a new rig.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include "tests/cli_runner.h"

namespace tensorcal {
namespace {

using ::testing::HasSubstr;

// The tool's output, stdout and stderr together, and its exit code.
struct Out {
  int code = -1;
  std::string text;
};

Out Tc(const std::string& args) {
  const testing::CommandResult r = testing::Tensorcal(args);
  return {r.code, r.all()};
}

// A simulator run by `tensorcal` in the background (sim-tmi, sim-platform) for
// a few seconds; where to reach it is the first line it prints.
class BackgroundTool {
 public:
  explicit BackgroundTool(const std::string& args) {
    pipe_ = popen(("'" TENSORCAL_CLI "' " + args).c_str(), "r");
    char line[256] = {};
    if (pipe_ && std::fgets(line, sizeof line, pipe_)) address_ = line;
    while (!address_.empty() && address_.back() == '\n') address_.pop_back();
  }
  BackgroundTool(const BackgroundTool&) = delete;
  BackgroundTool& operator=(const BackgroundTool&) = delete;
  ~BackgroundTool() {
    if (pipe_) pclose(pipe_);
  }
  const std::string& address() const { return address_; }

 private:
  FILE* pipe_ = nullptr;
  std::string address_;
};

BackgroundTool SimTmi(const std::string& args) {
  return BackgroundTool("sim-tmi --seconds 3 " + args);
}

TEST(TmiTool, ShowsReadingsAndRatesFromTheInstrument) {
  BackgroundTool sim = SimTmi("--rate 20 --field 51234.5");
  ASSERT_THAT(sim.address(), HasSubstr("/dev/pts/"));
  const Out o = Tc("tmi --device " + sim.address() + " --seconds 1.5");
  EXPECT_EQ(o.code, 0) << o.text;
  EXPECT_THAT(o.text, HasSubstr("51234."));
  EXPECT_THAT(o.text, HasSubstr("quality 99"));
  EXPECT_THAT(o.text, HasSubstr("serial:" + sim.address() + ": "));
  EXPECT_THAT(o.text, HasSubstr(" 0 garbage"));
}

TEST(TmiTool, TheSimulatedFieldDrifts) {
  BackgroundTool sim =
      SimTmi("--rate 20 --field 50000 --drift 3600000 --noise 0");  // 1000 nT/s
  const Out o = Tc("tmi --device " + sim.address() + " --seconds 1");
  EXPECT_EQ(o.code, 0) << o.text;
  // Readings from the first tenth of a second, then ones half a second later.
  EXPECT_THAT(o.text, ::testing::ContainsRegex(" 50[01][0-9][0-9]\\.[0-9]+ nT"));
  EXPECT_THAT(o.text, ::testing::ContainsRegex(" 50[5-9][0-9][0-9]\\.[0-9]+ nT"));
}

TEST(TmiTool, AnInstrumentAnsweringGarbageIsNamed) {
  BackgroundTool sim = SimTmi("--rate 20 --garbage 1");
  const Out o = Tc("tmi --device " + sim.address() + " --seconds 1");
  EXPECT_EQ(o.code, 2) << o.text;
  EXPECT_THAT(o.text, HasSubstr("is answering garbage"));
}

TEST(TmiTool, ASilentInstrumentIsNamed) {
  BackgroundTool sim = SimTmi("--rate 0.01");
  const Out o = Tc("tmi --device " + sim.address() + " --seconds 0.5");
  EXPECT_EQ(o.code, 2) << o.text;
  EXPECT_THAT(o.text, HasSubstr("sent nothing"));
}

TEST(TmiTool, AMissingOrMisconfiguredDeviceIsAnError) {
  Out o = Tc("tmi --device /dev/ttyNOPE0");
  EXPECT_EQ(o.code, 1);
  EXPECT_THAT(o.text, HasSubstr("serial:/dev/ttyNOPE0: cannot open"));
  o = Tc("tmi --device /dev/null");
  EXPECT_EQ(o.code, 1);
  EXPECT_THAT(o.text, HasSubstr("not a serial port"));
  o = Tc("tmi --device /dev/null --format nmea");
  EXPECT_EQ(o.code, 1);
  EXPECT_THAT(o.text, HasSubstr("unknown format 'nmea'"));
}

}  // namespace
}  // namespace tensorcal

namespace tensorcal {
namespace {

TEST(PlatformTool, ReadsAndMovesTheSimulatedPlatform) {
  BackgroundTool sim(
      "sim-platform --listen tcp://127.0.0.1:0 --rate 300 --settle 0.05 --seconds 3");
  ASSERT_THAT(sim.address(), HasSubstr("tcp://127.0.0.1:"));
  Out o = Tc("platform --endpoint " + sim.address());
  EXPECT_EQ(o.code, 0) << o.text;
  EXPECT_THAT(o.text, HasSubstr("roll     0.000°  pitch     0.000°  yaw     0.000°"));
  o = Tc("platform --endpoint " + sim.address() + " --move 20,-10,45 --timeout 5");
  EXPECT_EQ(o.code, 0) << o.text;
  EXPECT_THAT(
      o.text,
      HasSubstr("roll    20.000°  pitch   -10.000°  yaw    45.000°  in-position"));
}

TEST(PlatformTool, AMissingPlatformIsNamed) {
  const Out o = Tc("platform --endpoint tcp://127.0.0.1:1");
  EXPECT_EQ(o.code, 1);
  EXPECT_THAT(o.text,
              HasSubstr("platform tcp://127.0.0.1:1: reading input registers 0-7: cannot "
                        "connect: Connection refused"));
}

}  // namespace
}  // namespace tensorcal

namespace tensorcal {
namespace {

TEST(AdcTool, ShowsRatesAndChannelLevelsOfTheSimulatedCard) {
  const Out o = Tc("adc --driver sim --seconds 0.5 --rate 500");
  EXPECT_EQ(o.code, 0) << o.text;
  EXPECT_THAT(o.text, HasSubstr("adc sim: "));
  EXPECT_THAT(o.text, HasSubstr("frames/s, configured 500)"));
  EXPECT_THAT(o.text, HasSubstr("  ch11 "));
  EXPECT_THAT(o.text, ::testing::Not(HasSubstr("  ch12 ")));
}

TEST(AdcTool, ReplaysACaptureAtItsOwnPace) {
  const Out o = Tc("adc --driver replay --capture " TENSORCAL_TEST_DATA
                   "/sim-rig.tcap --seconds 1.3");
  EXPECT_EQ(o.code, 0) << o.text;
  EXPECT_THAT(o.text, HasSubstr("adc replay: 175 frames"));
}

TEST(AdcTool, AMissingOrMisconfiguredCardIsNamed) {
  Out o = Tc("adc --vid 1234 --pid 5678");
  EXPECT_EQ(o.code, 1);
  EXPECT_THAT(o.text, HasSubstr("adc 1234:5678: not found"));
  o = Tc("adc --rate 100000");
  EXPECT_EQ(o.code, 1);
  EXPECT_THAT(o.text, HasSubstr("misconfigured: rate × channels = 1200000 samples/s"));
  o = Tc("adc --driver carrier-pigeon");
  EXPECT_EQ(o.code, 1);
  EXPECT_THAT(o.text, HasSubstr("tensorcal adc: unknown driver 'carrier-pigeon' for the "
                                "adc (known: usb, sim, replay)"));
}

// The operator tools and the daemon open devices through one table, so a name
// it does not hold is refused in the same words by each: the CLI, tensorcald
// --check-config and tensorcald at start.
TEST(DeviceTools, AnUnknownDriverIsRefusedInTheSameWordsByTheToolsAndTheDaemon) {
  const std::string tmi_says =
      "unknown driver 'carrier-pigeon' for the tmi (known: serial, modbus, sim, replay)";
  const std::string platform_says =
      "unknown driver 'carrier-pigeon' for the platform (known: modbus, sim, manual, "
      "replay)";
  Out o = Tc("tmi --driver carrier-pigeon --device /dev/null");
  EXPECT_EQ(o.code, 1);
  EXPECT_THAT(o.text, HasSubstr("tensorcal tmi: " + tmi_says));
  o = Tc("platform --driver carrier-pigeon --endpoint tcp://127.0.0.1:1");
  EXPECT_EQ(o.code, 1);
  EXPECT_THAT(o.text, HasSubstr("tensorcal platform: " + platform_says));

  char dir[] = "/tmp/tensorcal-drivers-XXXXXX";
  ASSERT_NE(mkdtemp(dir), nullptr);
  const std::string conf = std::string(dir) + "/rig.toml";
  std::ofstream(conf) << "[daemon]\nstate_dir = \"" << dir
                      << "\"\n[adc]\ndriver = \"sim\"\n[platform]\ndriver = "
                         "\"carrier-pigeon\"\n[tmi]\ndriver = \"carrier-pigeon\"\n";
  for (const std::string& args : {" --check-config " + conf, " --config " + conf}) {
    const testing::CommandResult d = testing::RunCommand("'" TENSORCALD "'" + args);
    EXPECT_EQ(d.code, 1) << args;
    EXPECT_THAT(d.all(), HasSubstr("platform.driver: " + platform_says)) << args;
    EXPECT_THAT(d.all(), HasSubstr("tmi.driver: " + tmi_says)) << args;
    if (args.find("--check-config") != std::string::npos) {  // with file and line
      EXPECT_THAT(d.all(), HasSubstr("rig.toml:6: platform.driver: " + platform_says));
      EXPECT_THAT(d.all(), HasSubstr("rig.toml:8: tmi.driver: " + tmi_says));
    }
  }
  std::filesystem::remove_all(dir);
}

// `tensorcal tmi` and `platform` reach every backend of the table, not only the
// serial and Modbus ones they once opened by hand.
TEST(DeviceTools, TheTmiAndPlatformToolsOpenAnyBackendOfTheTable) {
  Out o = Tc("tmi --driver sim --seconds 1.5");
  EXPECT_EQ(o.code, 0) << o.text;
  EXPECT_THAT(o.text, HasSubstr("55000."));
  EXPECT_THAT(o.text, HasSubstr("serial:/dev/pts/"));
  o = Tc("tmi --driver replay --capture " TENSORCAL_TEST_DATA
         "/sim-rig.tcap --seconds 1.5");
  EXPECT_EQ(o.code, 0) << o.text;
  EXPECT_THAT(o.text, HasSubstr("tmi replay: 3 lines"));
  o = Tc("platform --driver replay --capture " TENSORCAL_TEST_DATA "/sim-rig.tcap");
  EXPECT_EQ(o.code, 0) << o.text;
  EXPECT_THAT(o.text, HasSubstr("roll "));
  o = Tc("tmi --driver replay --capture /nonexistent.tcap");
  EXPECT_EQ(o.code, 1);
  EXPECT_THAT(o.text, HasSubstr("/nonexistent.tcap"));
}

}  // namespace
}  // namespace tensorcal
