// The daemon's configuration: the examples are valid, and every problem of a
// bad one is reported with its file, line and key.
#include "daemon/config.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

namespace tensorcal::daemon {
namespace {

using ::testing::ElementsAre;
using ::testing::HasSubstr;

const std::string kConfig = TENSORCAL_SOURCE_DIR "/config";

TEST(Config, TheExamplesAreValid) {
  for (const char* f : {"/tensorcal.toml", "/sim-rig.toml"}) {
    const ConfigCheck c = CheckConfig(kConfig + f);
    EXPECT_TRUE(c.ok()) << f << ": " << (c.problems.empty() ? "" : c.problems[0]);
  }
  const Config c = CheckConfig(kConfig + "/tensorcal.toml").config;
  EXPECT_EQ(c.adc_driver, "usb");
  EXPECT_EQ(c.adc.vid, 0x3063);
  EXPECT_EQ(c.rig.channel_of[11], 11);
  EXPECT_EQ(c.platform.endpoint, "tcp://192.168.1.20:502");
  EXPECT_EQ(c.tmi_serial.parser.min_quality, 50);
  EXPECT_EQ(c.calibration.method, calib::Method::kArtificial);
  EXPECT_EQ(c.listen, "127.0.0.1:4850");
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
      ElementsAre(HasSubstr("rig.toml:16: weather: unknown section"),
                  HasSubstr("rig.toml:2: adc.driver: unknown driver 'firewire' for the "
                            "adc (known: usb, sim, replay)"),
                  HasSubstr("rig.toml:4: adc.vid: expected 4 hex digits"),
                  HasSubstr("rig.toml:3: adc.rate_hz: expected a whole number"),
                  HasSubstr("rig.toml:11: tmi.format: expected gsm19, g882 or regex"),
                  HasSubstr("rig.toml:13: calibration.quality: quality gate "
                            "max_tmi_rmse_nT must be positive"),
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
  const ConfigCheck c = CheckConfigText("[adc]\ndriver = \"replay\"\n", "r.toml");
  ASSERT_EQ(c.problems.size(), 1u);
  EXPECT_THAT(c.problems[0],
              HasSubstr("adc.capture: driver replay needs the capture file to play"));
}

}  // namespace
}  // namespace tensorcal::daemon
