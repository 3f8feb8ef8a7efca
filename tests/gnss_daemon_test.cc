// tensorcald with a receiver (docs/protocols.md#gnss-receiver): [gnss] driver = "gpsd"
// pointed at a real gpsd fed by gpsfake, and driver = "sim"; every TENSOR line carries
// the position, STATUS says what the receiver and the clock are doing, and the capture
// replays (`tensorcal replay`) to the same positions, byte for byte.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <functional>
#include <nlohmann/json.hpp>
#include <sstream>

#include "daemon/daemon.h"
#include "tests/cli_runner.h"
#include "tests/daemon_runner.h"
#include "tests/gpsfake.h"
#include "tests/temp_dir.h"

namespace tensorcal {
namespace {

using ::testing::HasSubstr;
using ::testing::StartsWith;
using testing::StreamClient;
namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;
const std::string kData = TENSORCAL_TEST_DATA;
// gpsfake takes a second or so to feed its gpsd: the retimed log starts then.
constexpr int64_t kWarmup = 1'500'000'000;

// A simulated rig with the [gnss] lines given.
void WriteRig(const fs::path& dir, const std::string& gnss, bool capture = false) {
  std::ofstream(dir / "rig.toml")
      << "[daemon]\nstate_dir = \"" << (dir / "state").string() << "\"\n"
      << "[adc]\ndriver = \"sim\"\nrate_hz = 200\n"
      << "[platform]\ndriver = \"manual\"\n[tmi]\ndriver = \"sim\"\n"
      << "[stream]\nlisten = \"127.0.0.1:0\"\noutput_rate_hz = 20\n"
      << "[capture]\nenabled = " << (capture ? "true" : "false") << "\n"
      << "[gnss]\n"
      << gnss;
}

// The daemon's STATUS, asked for as a client does.
nlohmann::json Status(StreamClient& s) {
  s.Send("{\"cmd\":\"status\"}\n");
  return s.Next("STATUS");
}

// Asks for STATUS until `ok` holds of it or `seconds` pass; the last one.
nlohmann::json StatusUntil(int port, double seconds,
                           const std::function<bool(const nlohmann::json&)>& ok) {
  nlohmann::json st;
  for (auto end = Clock::now() + std::chrono::duration<double>(seconds);
       Clock::now() < end;) {
    StreamClient s(port);
    st = Status(s);
    if (!st.is_null() && ok(st)) return st;
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
  }
  return st;
}

// The next TENSOR line with a fix (null if none comes in `seconds`).
nlohmann::json NextFixed(StreamClient& s, double seconds) {
  for (auto end = Clock::now() + std::chrono::duration<double>(seconds);
       Clock::now() < end;) {
    nlohmann::json j = s.Next("TENSOR");
    if (j.is_null()) continue;
    if (j.value("fix", 0) >= 2) return j;
  }
  return nlohmann::json();
}

// gpsd fed by gpsfake with the committed log, retimed to now: the lines carry
// its positions (on the log's straight line, within its ends), a 3-D fix at
// 10 m; the log's no-fix stretch shows in STATUS; killing gpsfake shows gpsd
// disconnected in STATUS, and the stream goes on.
TEST(GnssDaemon, WithGpsdTheLinesCarryTheLogsPositionsAndALostGpsdIsReported) {
  if (!testing::GpsFake::Available()) GTEST_SKIP() << testing::GpsFake::kMissing;
  testing::TempDir dir("gnssd");
  const fs::path log = kData + "/gnss/line.nmea";
  testing::GpsFake fake(testing::RetimeNmea(
      log, drivers::Timestamp::Now().utc_ns + kWarmup, dir.path() / "now.nmea"));
  ASSERT_TRUE(fake.WaitListening(60)) << "gpsfake did not start gpsd";
  WriteRig(dir.path(), "driver = \"gpsd\"\nserver = \"" + fake.server() + "\"\n");
  testing::Daemon d(dir.path() / "rig.toml", dir.path() / "log.txt");
  const int port = d.Port();
  ASSERT_GT(port, 0) << d.Log();
  StreamClient s(port, 30);
  int fixed = 0;
  for (int k = 0; k < 20; ++k) {
    const nlohmann::json j = NextFixed(s, 60);
    ASSERT_FALSE(j.is_null()) << "no TENSOR line with a fix\n" << d.Log();
    ++fixed;
    const double lat = j["lat"], lon = j["lon"];
    // The log runs from 52.0 N 5.0 E, 1e-5 of latitude and 2e-5 of longitude
    // per epoch for 120 epochs: on that line, within its ends (NMEA keeps
    // 1e-4 minutes, 1.7e-6 degrees).
    EXPECT_NEAR(lon - 5.0, 2 * (lat - 52.0), 4e-6) << j.dump();
    EXPECT_GE(lat, 52.0 - 2e-6);
    EXPECT_LE(lat, 52.0 + 119e-5 + 2e-6);
    EXPECT_EQ(j["fix"], 3);
    EXPECT_NEAR(j["alt"].get<double>(), 10.0, 1e-3);  // GGA's height above MSL
    EXPECT_TRUE(j["gnss_age_s"].is_number());
  }
  EXPECT_EQ(fixed, 20);
  nlohmann::json st = StatusUntil(port, 90, [](const nlohmann::json& j) {
    return j.contains("gnss") && j["gnss"]["state"] == "no_fix";
  });
  ASSERT_TRUE(st.contains("gnss")) << st.dump();
  EXPECT_EQ(st["gnss"]["state"], "no_fix") << "the log's no-fix stretch\n" << st.dump();
  EXPECT_EQ(st["gnss"]["driver"], "gpsd");
  EXPECT_EQ(st["devices"]["gnss"]["name"], "gnss gpsd " + fake.server()) << st.dump();
  fake.Stop();
  st = StatusUntil(port, 30, [](const nlohmann::json& j) {
    return j.contains("gnss") &&
           j["gnss"]["state"].get<std::string>().rfind("disconnected", 0) == 0;
  });
  EXPECT_THAT(st["gnss"]["state"].get<std::string>(), StartsWith("disconnected: "))
      << st.dump();
  EXPECT_THAT(st["devices"]["gnss"]["state"].get<std::string>(),
              StartsWith("disconnected: "));
  EXPECT_GT(st["counters"]["device_errors"].get<int>(), 0);
  // The stream goes on, the frames now without a fix they can trust.
  StreamClient after(port, 30);
  const nlohmann::json j = after.Next("TENSOR");
  ASSERT_FALSE(j.is_null()) << d.Log();
  EXPECT_TRUE(j.contains("fix"));
  EXPECT_THAT(d.Log(), HasSubstr("gnss: disconnected"));
  // gpsd back on its port: the receiver reconnects by itself (backoff ≤ 5 s).
  testing::GpsFake again(
      testing::RetimeNmea(log, drivers::Timestamp::Now().utc_ns + kWarmup,
                          dir.path() / "again.nmea"),
      0.1, fake.port());
  ASSERT_TRUE(again.WaitListening(60));
  st = StatusUntil(port, 60, [](const nlohmann::json& j) {
    return j.contains("gnss") && j["gnss"]["reconnects"].get<int>() >= 1 &&
           j["gnss"]["state"].get<std::string>().rfind("disconnected", 0) != 0;
  });
  EXPECT_GE(st["gnss"]["reconnects"].get<int>(), 1) << st.dump();
  EXPECT_EQ(st["devices"]["gnss"]["state"], "ok") << st.dump();
  EXPECT_FALSE(NextFixed(after, 60).is_null()) << "no fix after the reconnection";
  d.Signal(SIGTERM);
  EXPECT_EQ(d.Wait(20), 0) << d.Log();
}

// The simulated receiver: fresh 3-D fixes along the survey's first line, the
// device and the gnss member in STATUS, and the clock's state with a warning
// exactly when the kernel says the clock is not synchronised.
TEST(GnssDaemon, WithTheSimulatedReceiverTheLinesRunAlongTheSurvey) {
  testing::TempDir dir("gnssd");
  WriteRig(dir.path(),
           "driver = \"sim\"\nsim_origin_lat = 10.0\nsim_origin_lon = 20.0\n"
           "sim_speed_m_s = 5\nsim_rate_hz = 10\n");
  testing::Daemon d(dir.path() / "rig.toml", dir.path() / "log.txt");
  const int port = d.Port();
  ASSERT_GT(port, 0) << d.Log();
  StreamClient s(port, 30);
  double last_lat = 0;
  for (int k = 0; k < 30; ++k) {
    const nlohmann::json j = NextFixed(s, 60);
    ASSERT_FALSE(j.is_null()) << d.Log();
    EXPECT_EQ(j["fix"], 3);
    EXPECT_NEAR(j["lat"].get<double>(), 10.0, 0.01);
    EXPECT_NEAR(j["lon"].get<double>(), 20.0, 1e-9);  // the first line runs north
    EXPECT_GE(j["lat"].get<double>(), last_lat);
    last_lat = j["lat"];
    EXPECT_NEAR(j["alt"].get<double>(), 10.0, 1e-9);
    EXPECT_LT(j["gnss_age_s"].get<double>(), 2.0);
  }
  const nlohmann::json st = StatusUntil(port, 30, [](const nlohmann::json& j) {
    return j.contains("gnss") && j["gnss"]["state"] == "ok";
  });
  ASSERT_TRUE(st.contains("gnss")) << st.dump();
  EXPECT_EQ(st["gnss"]["state"], "ok") << st.dump();
  EXPECT_EQ(st["gnss"]["fix"], 3);
  EXPECT_EQ(st["gnss"]["satellites"], 12);
  EXPECT_EQ(st["devices"]["gnss"]["name"], "gnss sim");
  ASSERT_TRUE(st.contains("clock")) << st.dump();
  const bool sync = st["clock"]["synchronised"];
  EXPECT_EQ(st["clock"].contains("warning"), !sync) << st["clock"].dump();
  EXPECT_GE(st["clock"]["max_error_s"].get<double>(), 0);
  if (!sync) {
    EXPECT_THAT(d.Log(), HasSubstr("the system clock is not synchronised"));
  }
  d.Signal(SIGTERM);
  EXPECT_EQ(d.Wait(20), 0) << d.Log();
}

// The daemon records every TPV report in its capture, in the order its frames
// saw them; `tensorcal replay` of that capture gives the TENSOR lines it
// streamed, byte for byte: the same lat, lon, alt, fix, age and stale.
TEST(GnssDaemon, ACaptureWithGnssReplaysToTheLinesTheDaemonStreamed) {
  testing::TempDir dir("gnssd");
  WriteRig(dir.path(), "driver = \"sim\"\nsim_rate_hz = 10\nstale_s = 0.05\n", true);
  auto d = std::make_unique<daemon::Daemon>((dir.path() / "rig.toml").string());
  ASSERT_TRUE(d->Open());
  StreamClient c(d->port(), 0.02);
  ASSERT_TRUE(c.ok());
  std::vector<std::string> streamed;
  int fixed = 0;
  for (auto end = Clock::now() + std::chrono::seconds(120);
       Clock::now() < end && fixed < 40;) {
    d->Step();
    for (std::string l = c.Line(); !l.empty(); l = c.Line()) {
      if (l.find(R"("class":"TENSOR")") == std::string::npos) continue;
      streamed.push_back(l);
      fixed += l.find(R"("fix":3)") != std::string::npos;
    }
  }
  ASSERT_GE(fixed, 40) << streamed.size() << " TENSOR lines";
  d.reset();  // flushes the capture
  std::vector<fs::path> files;
  for (const auto& f : fs::directory_iterator(dir.path() / "state" / "captures"))
    files.push_back(f.path());
  ASSERT_EQ(files.size(), 1u);
  const testing::CommandResult r = testing::Tensorcal(
      "replay --capture '" + files[0].string() + "' --decimate 10 --out -");
  ASSERT_EQ(r.code, 0) << r.err;
  std::vector<std::string> replayed;
  std::istringstream in(r.out);
  for (std::string l; std::getline(in, l);)
    if (l.find(R"("class":"TENSOR")") != std::string::npos) replayed.push_back(l);
  ASSERT_GE(replayed.size(), streamed.size());  // the capture may hold a few more
  for (size_t k = 0; k < streamed.size(); ++k) ASSERT_EQ(replayed[k], streamed[k]) << k;
  // Both kinds of frame were there: held after a fix, and, with a stale_s this
  // short, stale ones (the daemon never waits for the next fix).
  EXPECT_THAT(streamed, ::testing::Contains(HasSubstr(R"("fix":3)")));
  EXPECT_THAT(streamed, ::testing::Contains(HasSubstr(R"("gnss_stale":true)")));
}

// --check-config holds the [gnss] section to its table: a server that is not
// HOST:PORT, a driver that does not exist, a survey that does not move.
TEST(GnssDaemon, CheckConfigNamesEveryBadGnssKey) {
  testing::TempDir dir("gnssd");
  WriteRig(dir.path(), "driver = \"gps\"\nserver = \"localhost\"\n");
  testing::CommandResult r =
      testing::RunCommand(std::string("'") + TENSORCALD + "' --check-config '" +
                          (dir.path() / "rig.toml").string() + "'");
  EXPECT_NE(r.code, 0);
  EXPECT_THAT(r.all(), HasSubstr("gnss.driver: unknown driver 'gps' for the gnss (known: "
                                 "gpsd, sim, replay, none)"));
  EXPECT_THAT(r.all(), HasSubstr("gnss.server: expected HOST:PORT"));
  WriteRig(dir.path(), "driver = \"sim\"\nsim_speed_m_s = 0\n");
  r = testing::RunCommand(std::string("'") + TENSORCALD + "' --check-config '" +
                          (dir.path() / "rig.toml").string() + "'");
  EXPECT_NE(r.code, 0);
  EXPECT_THAT(r.all(), HasSubstr("gnss.sim_speed_m_s"));
  WriteRig(dir.path(), "driver = \"gpsd\"\nserver = \"[::1]:2947\"\n");
  r = testing::RunCommand(std::string("'") + TENSORCALD + "' --check-config '" +
                          (dir.path() / "rig.toml").string() + "'");
  EXPECT_EQ(r.code, 0) << r.all();
}

}  // namespace
}  // namespace tensorcal
