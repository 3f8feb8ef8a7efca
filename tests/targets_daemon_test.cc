// Targets live: a forked tensorcald drives its simulated rig over a survey with
// three buried targets, with a calibration in force from the start, and reports
// each target as it passes it: a TARGET line on the stream, a message on a real
// mosquitto broker, and the GeoJSON beside its NetCDF survey file. Then
// `tensorcal replay --targets` of the daemon's own capture gives the same file.
#include <gtest/gtest.h>
#include <signal.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>

#include "cli_runner.h"
#include "daemon_runner.h"
#include "formats/atomic_file.h"
#include "formats/stream_json.h"
#include "locate/local_frame.h"
#include "mosquitto_broker.h"
#include "stream_client.h"
#include "temp_dir.h"

namespace tensorcal {
namespace {

namespace fs = std::filesystem;
using testing::Broker;
using testing::Daemon;
using testing::Subscriber;
using testing::TempDir;
using testing::Tensorcal;
using testing::WaitFor;

constexpr double kSpeed = 4, kWindow = 10;  // m/s, m
// East, north (m from the survey's origin), depth (m), moment (A·m²: E, N, U).
const double kTruth[3][6] = {{1.0, 6, 0.6, 0.3, 0.5, -0.8},
                             {1.2, 14, 0.9, -0.8, 0.4, 0.6},
                             {0.8, 22, 0.5, 0.2, -0.3, -0.4}};

std::string RigToml(const fs::path& dir, int broker_port) {
  std::ostringstream t;
  t.precision(12);
  t << "[daemon]\nstate_dir = \"" << (dir / "state").string() << "\"\n"
    << "[adc]\ndriver = \"sim\"\nrate_hz = 500\n"
    << "[platform]\ndriver = \"sim\"\nendpoint = \"tcp://127.0.0.1:0\"\n"
    << "[tmi]\ndriver = \"sim\"\n"
    << "[stream]\nlisten = \"127.0.0.1:0\"\noutput_rate_hz = 50\n"
    << "[gnss]\ndriver = \"sim\"\nsim_line_length_m = 30\nsim_line_spacing_m = 2\n"
    << "sim_speed_m_s = " << kSpeed << "\nsim_rate_hz = 10\n"
    << "[geometry]\nheight_m = 0.4\n"
    << "[netcdf]\nenabled = true\nflush_s = 0.5\n"
    << "[mqtt]\nenabled = true\nbroker = \"mqtt://127.0.0.1:" << broker_port
    << "\"\nrig_id = \"t1\"\n"
    << "[targets]\nenabled = true\nwindow_m = " << kWindow << "\n";
  const locate::LocalFrame f(52.0, 5.0);
  for (const auto& p : kTruth) {
    const auto [lat, lon] = f.ToLatLon(p[0], p[1]);
    t << "[[sim.target]]\nlat = " << lat << "\nlon = " << lon << "\ndepth_m = " << p[2]
      << "\nmoment_Am2 = [" << p[3] << ", " << p[4] << ", " << p[5] << "]\n";
  }
  return t.str();
}

TEST(TargetsLive, TheDaemonReportsEachTargetAsItPassesOnEveryOutputAndReplayAgrees) {
  TempDir tmp("targets-live");
  const fs::path d = tmp.path();
  // A calibration from a simulated session of the same (paper) rig, in force at start.
  ASSERT_EQ(
      Tensorcal("simulate --paper --seed 2 --out '" + (d / "p.csv").string() + "'").code,
      0);
  ASSERT_EQ(Tensorcal("calibrate --postures '" + (d / "p.csv").string() + "' --out '" +
                      (d / "cal.json").string() + "'")
                .code,
            0);
  fs::create_directories(d / "state" / "calibrations");
  fs::copy_file(d / "cal.json", d / "state" / "calibrations" / "active.json");
  Broker broker(d);
  ASSERT_TRUE(broker.Start());
  Subscriber sub(broker.port(), "tensorcal/t1/target");
  ASSERT_TRUE(sub.WaitSubscribed());
  std::ofstream(d / "rig.toml") << RigToml(d, broker.port());
  Daemon daemon(d / "rig.toml", d / "log.txt");
  ASSERT_GT(daemon.Port(), 0) << daemon.Log();
  testing::StreamClient c(daemon.Port(), 30);

  // Three distinct targets on the stream, each soon after the rig passed it.
  std::map<int, nlohmann::json> live;
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (live.size() < 3 && std::chrono::steady_clock::now() < until) {
    const nlohmann::json t = c.Next("TARGET");
    ASSERT_FALSE(t.is_null()) << daemon.Log();
    const int64_t now = std::chrono::duration_cast<std::chrono::nanoseconds>(
                            std::chrono::system_clock::now().time_since_epoch())
                            .count();
    const int64_t passed = *formats::ParseIsoTime(t["time"].get<std::string>());
    EXPECT_LE((now - passed) / 1e9, kWindow / 2 / kSpeed + 1) << t.dump();
    EXPECT_GT(t["seq"].get<int>(), 0);
    EXPECT_FALSE(t["calibration"].get<std::string>().empty());
    live.emplace(t["id"].get<int>(), t);
  }
  ASSERT_EQ(live.size(), 3u) << daemon.Log();
  const locate::LocalFrame f(52.0, 5.0);
  for (const auto& [id, t] : live) {
    const calib::Vec3 p = f.ToEnu(t["lat"].get<double>(), t["lon"].get<double>());
    double best = 1e9;
    for (const auto& truth : kTruth) {
      const double e = std::hypot(p.x() - truth[0], p.y() - truth[1]);
      if (e < best) best = e;
    }
    EXPECT_LT(best, 0.15) << t.dump();
  }
  ASSERT_TRUE(WaitFor([&] { return sub.count("/target") >= 3; }, 10));
  for (const Subscriber::Message& m : sub.messages())
    EXPECT_FALSE(m.retained) << m.payload;

  // The survey over (both lines driven and the last target left behind), stop.
  std::this_thread::sleep_for(std::chrono::seconds(4));
  daemon.Signal(SIGTERM);
  ASSERT_EQ(daemon.Wait(20), 0) << daemon.Log();
  std::vector<fs::path> geojson, captures;
  for (const auto& e : fs::directory_iterator(d / "state" / "survey"))
    if (e.path().string().ends_with(".targets.geojson")) geojson.push_back(e.path());
  for (const auto& e : fs::directory_iterator(d / "state" / "captures"))
    if (e.path().extension() == ".tcap") captures.push_back(e.path());
  ASSERT_EQ(geojson.size(), 1u);
  ASSERT_EQ(captures.size(), 1u);
  const auto written = formats::ReadFile(geojson[0].string());
  ASSERT_TRUE(written);
  const nlohmann::json file = nlohmann::json::parse(*written);
  EXPECT_EQ(file["features"].size(), 3u) << *written;

  // The replay of the day's capture, with the calibration that was in force.
  const auto r = Tensorcal("replay --capture '" + captures[0].string() +
                           "' --calibration '" + (d / "cal.json").string() +
                           "' --format netcdf --out '" + (d / "r.nc").string() +
                           "' --targets '" + (d / "r.geojson").string() + "'");
  ASSERT_EQ(r.code, 0) << r.all();
  const auto replayed = formats::ReadFile((d / "r.geojson").string());
  ASSERT_TRUE(replayed);
  EXPECT_EQ(*replayed, *written);  // no wall-clock field: times are the frames'
}

}  // namespace
}  // namespace tensorcal
