// Reload, key by key: every key of the daemon's table is changed alone in the
// file of a running tensorcald (simulated rig), SIGHUP is sent, and the log
// must say what the reload did with that key: in effect now, its device
// reopened, in effect from the next session, or needs a restart. None may be
// silently ignored (docs/daemon.md#reload).
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <fstream>
#include <map>

#include "daemon/config.h"
#include "tests/daemon_runner.h"
#include "tests/key_values.h"
#include "tests/session_files.h"
#include "tests/temp_dir.h"

namespace tensorcal {
namespace {

using daemon::ConfigKeys;
using formats::FormatKeyValue;
using formats::Key;
using formats::KeyValue;
using testing::Daemon;
using testing::StreamClient;
namespace fs = std::filesystem;

class ReloadTest : public ::testing::Test {
 protected:
  // The simulated rig, as TOML literals by key; channels 2..13 of 0..15 so that
  // either end of the card's range can move, and 14, 15 free for temperatures.
  std::map<std::string, std::string> Base() const {
    return {{"daemon.state_dir", "\"" + (tmp_.path() / "state").string() + "\""},
            {"adc.driver", "\"sim\""},
            {"adc.rate_hz", "200"},
            {"adc.last_channel", "15"},
            {"adc.channel_of", "[2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13]"},
            {"temperature.channels", "[14, 15]"},
            {"platform.driver", "\"sim\""},
            {"platform.endpoint", "\"tcp://127.0.0.1:0\""},
            {"tmi.driver", "\"sim\""},
            {"stream.listen", "\"127.0.0.1:0\""},
            {"stream.output_rate_hz", "20"},
            {"capture.enabled", "false"},
            {"calibration.plan", "\"random:20\""}};
  }
  void Write(const std::map<std::string, std::string>& keys) {
    std::map<std::string, std::string> sections;
    for (const auto& [k, v] : keys)
      sections[formats::KeySection(k)] += formats::KeyLeaf(k) + " = " + v + "\n";
    std::ofstream f(tmp_.path() / "rig.toml");
    for (const auto& [s, body] : sections) f << "[" << s << "]\n" << body;
  }
  testing::TempDir tmp_{"reload"};
};

// Another valid value of the key for the simulated rig.
KeyValue Another(const Key<daemon::Config>& k, const KeyValue& now, const fs::path& tmp) {
  static const std::map<std::string, KeyValue> special = {
      {"adc.driver", std::string("usb")},  // no card here: it keeps its settings
      {"adc.vid", std::string("abcd")},
      {"adc.pid", std::string("abcd")},
      {"adc.first_channel", int64_t{1}},
      {"adc.last_channel", int64_t{14}},
      {"adc.range_v", 5.0},
      {"adc.sim_unplug_at_s", 1000.0},
      {"platform.sim_silent_after_s", 1000.0},
      {"platform.sim_silent_for_s", 5.0},
      {"platform.driver", std::string("manual")},
      {"platform.endpoint", std::string("tcp://127.0.0.1:1")},
      {"tmi.driver", std::string("serial")},
      {"tmi.device", std::string("/dev/null")},
      {"tmi.baud", int64_t{9600}},
      {"tmi.regex", std::string("(?<field>[0-9.]+)")},
      {"tmi.endpoint", std::string("tcp://127.0.0.1:1504")},
      {"calibration.session", std::string("reload-test")},
      {"calibration.plan", std::string("random:30")},
      {"stream.listen", std::string("127.0.0.1:1")},
      {"stream.output_rate_hz", 40.0},
      {"temperature.offset_C", std::vector<double>{1.5}},  // 0 doubled is 0
      {"gnss.driver", std::string("sim")},
      {"gnss.server", std::string("127.0.0.1:2948")},
  };
  if (auto it = special.find(k.spec.name); it != special.end()) return it->second;
  if (k.spec.name == "daemon.state_dir") return (tmp / "state2").string();
  if (k.spec.name == "stream.file") return (tmp / "lines.ndjson").string();
  if (k.spec.name == "adc.capture") return (tmp / "none.tcap").string();
  if (k.spec.name == "calibration.combine") {  // must be a session that reads
    testing::WriteEarlierSession(tmp / "state", "earlier");
    return std::vector<std::string>{"earlier"};
  }
  if (k.spec.name == "adc.sim_scenario") {  // must be a scenario that reads
    std::ofstream(tmp / "scenario.toml") << "presets = \"paper\"\n";
    return (tmp / "scenario.toml").string();
  }
  return testing::Nudged(k.spec, now);
}

TEST_F(ReloadTest, EveryKeyChangedAloneIsAppliedOrReportedAsNeedingARestart) {
  const std::map<std::string, std::string> base = Base();
  Write(base);
  const daemon::ConfigCheck start =
      daemon::CheckConfig((tmp_.path() / "rig.toml").string());
  ASSERT_TRUE(start.ok()) << start.problems[0];
  Daemon d(tmp_.path() / "rig.toml", tmp_.path() / "log.txt");
  const int port = d.Port();
  ASSERT_GT(port, 0) << d.Log();
  int tried = 0;
  for (const Key<daemon::Config>& k : ConfigKeys().keys()) {
    if (k.spec.name == "geometry.layout") continue;  // it has one value only
    SCOPED_TRACE(k.spec.name);
    const KeyValue from = k.get(start.config), to = Another(k, from, tmp_.path());
    ASSERT_NE(FormatKeyValue(from), FormatKeyValue(to));
    std::map<std::string, std::string> next = base;
    next[k.spec.name] = FormatKeyValue(to);
    Write(next);
    const daemon::ConfigCheck c =
        daemon::CheckConfig((tmp_.path() / "rig.toml").string());
    ASSERT_TRUE(c.ok()) << c.problems[0];
    d.Signal(SIGHUP);
    const std::string said = "reload: " + k.spec.name + ": " + FormatKeyValue(from) +
                             " -> " + FormatKeyValue(to) + ": ";
    bool seen = false;
    for (int w = 0; w < 1000 && !seen; ++w) {
      seen = d.Log().find(said) != std::string::npos;
      if (!seen) std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    ASSERT_TRUE(seen) << "no word of " << said << "\n"
                      << d.Log().substr(d.Log().size() > 3000 ? d.Log().size() - 3000
                                                              : 0);
    const std::string log = d.Log();
    const std::string rest = log.substr(log.find(said) + said.size(), 40);
    // What the table says, or DiffConfigs for a key whose effect depends on
    // another (the endpoint of a simulated platform).
    const std::vector<daemon::KeyChange> diff =
        daemon::DiffConfigs(start.config, c.config);
    ASSERT_EQ(diff.size(), 1u);
    EXPECT_EQ(diff[0].needs_restart, k.spec.reload == formats::Reload::kRestart ||
                                         k.spec.name == "platform.endpoint");
    EXPECT_THAT(
        rest, ::testing::ContainsRegex(diff[0].needs_restart
                                           ? "^needs a restart"
                                           : "^(in effect now|its device is reopened|in "
                                             "effect from the next session)"));
    ++tried;
  }
  EXPECT_EQ(tried + 1, static_cast<int>(ConfigKeys().keys().size()));  // all but layout
  EXPECT_THAT(d.Log(), ::testing::Not(::testing::HasSubstr("reload refused")));
  StreamClient s(port);  // it still streams after every reload
  EXPECT_FALSE(s.Next("TENSOR").is_null());
  d.Signal(SIGTERM);
  EXPECT_EQ(d.Wait(10.0), 0);
}

// A key a reload once ignored: after output_rate_hz 20 → 40 and SIGHUP, the
// stream runs at 40 Hz (a session's sample count expects that rate).
TEST_F(ReloadTest, TheOutputRateChangesOnReload) {
  std::map<std::string, std::string> keys = Base();
  Write(keys);
  Daemon d(tmp_.path() / "rig.toml", tmp_.path() / "log.txt");
  const int port = d.Port();
  ASSERT_GT(port, 0) << d.Log();
  StreamClient s(port);
  auto rate = [&s] {
    const double t0 = s.Next("TENSOR")["t"].get<double>();
    double t1 = t0;
    for (int k = 0; k < 40; ++k) t1 = s.Next("TENSOR")["t"].get<double>();
    return 40 / (t1 - t0);
  };
  EXPECT_NEAR(rate(), 20, 2);
  keys["stream.output_rate_hz"] = "40";
  Write(keys);
  d.Signal(SIGHUP);
  for (int w = 0; w < 500 && d.Log().find("stream.output_rate_hz") == std::string::npos;
       ++w)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  for (int k = 0; k < 40; ++k) s.Next("TENSOR");  // those of the old rate
  EXPECT_NEAR(rate(), 40, 4);
  d.Signal(SIGTERM);
  EXPECT_EQ(d.Wait(10.0), 0);
}

}  // namespace
}  // namespace tensorcal
