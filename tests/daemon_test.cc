// tensorcald as its own process on a simulated rig, through its TCP stream.
#include <arpa/inet.h>
#include <fcntl.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <regex>
#include <sstream>
#include <thread>

#include "capture/capture.h"
#include "formats/atomic_file.h"
#include "tests/cli_runner.h"
#include "tests/daemon_runner.h"
#include "tests/temp_dir.h"
#include "tests/tmpfs.h"

namespace tensorcal {
namespace {

using testing::Daemon;
using ::testing::HasSubstr;
using testing::StreamClient;
namespace fs = std::filesystem;

// RMS over the six measured components of `n` TENSOR lines.
double TensorRms(StreamClient& s, int n, std::string* calibration) {
  double sum = 0;
  for (int k = 0; k < n; ++k) {
    const nlohmann::json j = s.Next("TENSOR");
    if (j.is_null()) return NAN;
    *calibration = j["calibration"];
    for (const char* c : {"Bxx", "Bxy", "Bxz", "Byx", "Byy", "Byz"})
      sum += j[c].get<double>() * j[c].get<double>();
  }
  return std::sqrt(sum / (6.0 * n));
}

class DaemonTest : public ::testing::Test {
 protected:
  void SetUp() override {
    state_ = tmp_.path() / "state";
    WriteConfig("");
  }
  // A simulated rig; `session` names a calibration session (20 random postures);
  // `faults` adds lines per section ("adc", "platform", "tmi").
  void WriteConfig(const std::string& session,
                   std::map<std::string, std::string> extra = {}) {
    const std::string sampler = extra.count("sampler")
                                    ? extra["sampler"]
                                    : "window_s = 0.5\nstill_sd_nT = 3.0\nstill_hold_s = "
                                      "0.2\nmove_timeout_s = 20\n";
    std::ofstream(tmp_.path() / "rig.toml")
        << "[daemon]\nstate_dir = \"" << state_.string() << "\"\n"
        << "[adc]\ndriver = \"sim\"\nrate_hz = 200\n"
        << extra["adc"]
        << "[platform]\ndriver = \"sim\"\nendpoint = \"tcp://127.0.0.1:0\"\n"
        << extra["platform"] << "[tmi]\ndriver = \"sim\"\n"
        << extra["tmi"] << "[stream]\nlisten = \"127.0.0.1:0\"\noutput_rate_hz = 20\n"
        << extra["stream"] << "[sampler]\n"
        << sampler << "[calibration]\nsession = \"" << session
        << "\"\nplan = \"random:20\"\n";
  }
  // session.json, or an empty object while the daemon has not written it yet.
  nlohmann::json SessionJson(const std::string& name) {
    auto t = formats::ReadFile((state_ / "sessions" / name / "session.json").string());
    nlohmann::json j =
        t ? nlohmann::json::parse(*t, nullptr, false) : nlohmann::json::object();
    return j.is_object() ? j : nlohmann::json::object();
  }
  testing::TempDir tmp_{"daemon"};
  fs::path state_;
};

// 1 nT of sensor noise and 3.05 nT ADC steps, averaged over 10 frames (200 Hz
// to 20 Hz), differenced over 0.5 m: the tensor noise of a perfect calibration.
const double kFloor =
    std::sqrt(1.0 + 3.05 * 3.05 / 12) / std::sqrt(10.0) * std::sqrt(2.0) / 0.5;

TEST_F(DaemonTest, ASessionStartedByReloadCalibratesTheRigAndTheStreamSwitches) {
  Daemon d(tmp_.path() / "rig.toml", tmp_.path() / "log.txt");
  const int port = d.Port();
  ASSERT_GT(port, 0) << d.Log();
  StreamClient s(port);
  EXPECT_EQ(s.Next()["class"], "VERSION");
  std::string cal;
  const double before = TensorRms(s, 20, &cal);
  EXPECT_EQ(cal, "");
  EXPECT_GT(before, 10 * 3 * kFloor);  // raw sensors: far above the noise

  WriteConfig("first");  // the operator names a session and reloads
  d.Signal(SIGHUP);
  const nlohmann::json announced = s.Next("CALIBRATION");
  ASSERT_FALSE(announced.is_null()) << d.Log();
  EXPECT_EQ(announced["verdict"], "pass");
  TensorRms(s, 5, &cal);  // frames already on their way
  const double after = TensorRms(s, 40, &cal);
  EXPECT_EQ(cal, announced["id"]);
  EXPECT_LT(after, 3 * kFloor) << "floor " << kFloor;

  const nlohmann::json js = SessionJson("first");
  EXPECT_EQ(js["state"], "done");
  EXPECT_EQ(js["verdict"], "pass");
  EXPECT_EQ(js["postures_kept"], 20);
  for (const char* f : {"postures.csv", "calibration.json", "log.txt", "report.html"}) {
    EXPECT_TRUE(fs::exists(state_ / "sessions" / "first" / f)) << f;
  }
  EXPECT_TRUE(fs::exists(js["capture"].get<std::string>()));
  EXPECT_TRUE(fs::exists(state_ / "calibrations" / "active.json"));

  s.Send("{\"cmd\":\"status\"}\n");
  const nlohmann::json st = s.Next("STATUS");
  EXPECT_EQ(st["calibration"], announced["id"]);
  EXPECT_THAT(st["session"].get<std::string>(), HasSubstr("done 20/20"));
  EXPECT_EQ(st["counters"]["gaps"], 0);

  const auto t0 = std::chrono::steady_clock::now();
  d.Signal(SIGTERM);
  EXPECT_EQ(d.Wait(2.0), 0) << d.Log();
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(),
            2.0);
  // Nothing recorded was lost: the capture replays every frame the daemon counted.
  const fs::path capture = js["capture"].get<std::string>();
  const auto rep =
      testing::Tensorcal("replay --capture '" + capture.string() + "' --out /dev/null");
  ASSERT_EQ(rep.code, 0) << rep.err;
  std::smatch m, n;
  ASSERT_TRUE(std::regex_search(rep.err, m, std::regex(R"(\((\d+) frames)")));
  const std::string log = d.Log();
  ASSERT_TRUE(std::regex_search(log, n, std::regex(R"(stopped: (\d+) frames)"))) << log;
  EXPECT_EQ(m[1], n[1]);
}

TEST_F(DaemonTest, ASessionKilledMidwayResumesFromItsLastPostureAfterRestart) {
  WriteConfig("second");
  {
    Daemon d(tmp_.path() / "rig.toml", tmp_.path() / "log1.txt");
    ASSERT_GT(d.Port(), 0) << d.Log();
    for (int k = 0; k < 600 && SessionJson("second").value("postures_kept", 0) < 6; ++k) {
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    d.Signal(SIGKILL);  // a power cut
    d.Wait(2.0);
  }
  const int kept = SessionJson("second").value("postures_kept", 0);
  ASSERT_GE(kept, 6);
  ASSERT_LT(kept, 20);
  EXPECT_EQ(SessionJson("second")["state"], "running");
  auto csv =
      formats::ReadFile((state_ / "sessions" / "second" / "postures.csv").string());
  ASSERT_TRUE(csv);  // whole, and readable: written atomically after every posture
  Daemon d(tmp_.path() / "rig.toml", tmp_.path() / "log2.txt");
  ASSERT_GT(d.Port(), 0) << d.Log();
  for (int k = 0; k < 1200 && SessionJson("second").value("state", "") == "running";
       ++k) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  const nlohmann::json js = SessionJson("second");
  EXPECT_EQ(js["state"], "done") << d.Log();
  EXPECT_EQ(js["postures_kept"], 20);
  const std::string log =
      *formats::ReadFile((state_ / "sessions" / "second" / "log.txt").string());
  EXPECT_THAT(log,
              HasSubstr("resuming at posture " + std::to_string(kept + 1) + " of 20"));
}

// The faults a field rig sees: each time the daemon keeps running, reports the
// fault, and loses no recorded data.
TEST_F(DaemonTest, FaultsAreReportedAndTheDaemonKeepsStreaming) {
  WriteConfig(
      "", {{"adc", "sim_unplug_at_s = 1.5\nsim_unplug_for_s = 0.5\n"},
           {"tmi", "sim_garbage = 0.5\n"},
           {"stream", "file = \"" + (tmp_.path() / "survey.ndjson").string() + "\"\n"}});
  Daemon d(tmp_.path() / "rig.toml", tmp_.path() / "log.txt");
  const int port = d.Port();
  ASSERT_GT(port, 0) << d.Log();
  StreamClient fast(port);
  StreamClient stalled(port);  // connects and never reads
  int gaps = 0, tensors = 0, tmi = 0;
  std::string gap_reason;
  const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(4);
  while (std::chrono::steady_clock::now() < end) {
    const nlohmann::json j = fast.Next();
    ASSERT_FALSE(j.is_null()) << "the stream stopped";
    if (j["class"] == "TENSOR") {
      ++tensors;
      if (j.value("gap", false)) {
        ++gaps;
        gap_reason = j["gap_reason"];
      }
    }
    if (j["class"] == "TMI") ++tmi;
  }
  EXPECT_GT(tensors, 50);  // 20 Hz, less the half second unplugged
  EXPECT_EQ(gaps, 1);      // the unplug, marked in the stream
  EXPECT_EQ(gap_reason, "unplugged");
  EXPECT_GT(tmi, 5);  // good magnetometer lines still come through
  fast.Send("{\"cmd\":\"status\"}\n");
  const nlohmann::json st = fast.Next("STATUS");
  EXPECT_EQ(st["counters"]["adc_unplugs"], 1);
  EXPECT_EQ(st["devices"]["adc"]["state"], "ok");  // back after the unplug
  EXPECT_EQ(st["devices"]["tmi"]["name"].get<std::string>().rfind("serial:/dev/pts/", 0),
            0u);
  EXPECT_EQ(st["counters"]["gaps"], 1);
  EXPECT_GT(st["counters"]["tmi_garbage"].get<int>(), 3);  // garbage counted, not read
  EXPECT_EQ(st["client"]["dropped"], 0);  // the stalled client slowed no one
  EXPECT_THAT(d.Log(), HasSubstr("adc sim: the card is gone"));
  d.Signal(SIGTERM);
  EXPECT_EQ(d.Wait(2.0), 0);
  // The file sink holds the same TENSOR lines, the gap marked, every line whole.
  std::istringstream survey(*formats::ReadFile((tmp_.path() / "survey.ndjson").string()));
  int file_tensors = 0, file_gaps = 0;
  for (std::string l; std::getline(survey, l);) {
    const nlohmann::json j = nlohmann::json::parse(l);
    ++file_tensors;
    file_gaps += j.value("gap", false);
  }
  EXPECT_GE(file_tensors, tensors);
  EXPECT_EQ(file_gaps, 1);
  // Every frame the daemon counted is in the capture, gap marker included.
  const fs::path capture = fs::directory_iterator(state_ / "captures")->path();
  const auto rep =
      testing::Tensorcal("replay --capture '" + capture.string() + "' --out /dev/null");
  ASSERT_EQ(rep.code, 0) << rep.err;
  EXPECT_THAT(rep.err, HasSubstr(" 1 gaps)"));
  // The magnetometer's readings are in it as the lines received, and replay
  // through its parser (rejected lines are records of their own, with why).
  std::smatch lines;
  ASSERT_TRUE(std::regex_search(
      rep.err, lines, std::regex(R"((\d+) magnetometer lines \((\d+) readings\))")));
  EXPECT_EQ(lines[1], lines[2]);
  EXPECT_GT(std::stoi(lines[2]), 5);
  std::smatch m, n;
  ASSERT_TRUE(std::regex_search(rep.err, m, std::regex(R"(\((\d+) frames)")));
  const std::string log = d.Log();
  ASSERT_TRUE(std::regex_search(log, n, std::regex(R"(stopped: (\d+) frames)"))) << log;
  EXPECT_EQ(m[1], n[1]);
}

TEST_F(DaemonTest, APlatformThatStopsAnsweringFailsTheSessionNotTheDaemon) {
  WriteConfig(
      "hung",
      {{"platform", "sim_silent_after_s = 3\ntimeout_ms = 200\nretries = 1\n"},
       {"sampler",
        "window_s = 0.5\nstill_hold_s = 0.2\nmove_timeout_s = 1\nmax_retries = 0\n"
        "outage_s = 2\n"}});
  fs::create_directories(state_ / "calibrations");
  std::ofstream(state_ / "calibrations" / "active.json")
      << "{\"format\": \"tensorcal-calibration/1\"}";  // whatever was there
  const std::string before =
      *formats::ReadFile((state_ / "calibrations" / "active.json").string());
  Daemon d(tmp_.path() / "rig.toml", tmp_.path() / "log.txt");
  const int port = d.Port();
  ASSERT_GT(port, 0) << d.Log();
  for (int k = 0; k < 1200 && SessionJson("hung").value("state", "") != "failed"; ++k) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  const nlohmann::json js = SessionJson("hung");
  ASSERT_EQ(js["state"], "failed") << d.Log();
  ASSERT_FALSE(js["dropped"].empty());
  // Named by endpoint and registers (whichever request was under way), retried.
  const std::string why = js["dropped"][0]["reason"];
  EXPECT_THAT(why, HasSubstr("platform tcp://127.0.0.1:"));
  EXPECT_THAT(why, ::testing::ContainsRegex("(writing holding|reading input) registers"));
  EXPECT_THAT(why, HasSubstr("(after 2 tries)"));
  EXPECT_EQ(*formats::ReadFile((state_ / "calibrations" / "active.json").string()),
            before);     // never replaced
  StreamClient s(port);  // and the daemon still streams
  EXPECT_EQ(s.Next()["class"], "VERSION");
  EXPECT_FALSE(s.Next("TENSOR").is_null());
  EXPECT_TRUE(fs::exists(state_ / "sessions" / "hung" /
                         "postures.csv"));  // what was recorded stays
  d.Signal(SIGTERM);
  EXPECT_EQ(d.Wait(2.0), 0);
}

TEST_F(DaemonTest, AReloadReopensOnlyTheDevicesWhoseSettingsChanged) {
  Daemon d(tmp_.path() / "rig.toml", tmp_.path() / "log.txt");
  const int port = d.Port();
  ASSERT_GT(port, 0) << d.Log();
  StreamClient s(port);
  s.Next("TENSOR");
  // The magnetometer's settings change: it is reopened, the card streams on.
  WriteConfig("", {{"tmi", "min_quality = 20\n"}});
  d.Signal(SIGHUP);
  int last = -1;
  for (int k = 0; k < 40; ++k) {
    const nlohmann::json j = s.Next("TENSOR");
    ASSERT_FALSE(j.is_null());
    EXPECT_FALSE(j.value("gap", false)) << "the card's stream was interrupted";
    if (last >= 0) {
      EXPECT_EQ(j["seq"].get<int>(), last + 1);
    }
    last = j["seq"];
  }
  EXPECT_THAT(d.Log(), HasSubstr("reload: the magnetometer was reopened"));
  EXPECT_THAT(d.Log(), ::testing::Not(HasSubstr("the card was reopened")));
  EXPECT_FALSE(s.Next("TMI").is_null());  // and it reads again
  // Now the card's: it is reopened and the break is marked.
  WriteConfig("", {{"tmi", "min_quality = 20\n"}, {"adc", "transfers = 8\n"}});
  d.Signal(SIGHUP);
  bool gap = false;
  for (int k = 0; k < 100 && !gap; ++k) {
    const nlohmann::json j = s.Next("TENSOR");
    ASSERT_FALSE(j.is_null());
    if (j.value("gap", false)) {
      gap = true;
      EXPECT_EQ(j["gap_reason"], "the card was reopened by a reload");
    }
  }
  EXPECT_TRUE(gap);
  EXPECT_THAT(d.Log(), HasSubstr("reload: the card was reopened"));
  d.Signal(SIGTERM);
  EXPECT_EQ(d.Wait(2.0), 0);
}

// STATUS's view of the capture: {"state":…,"dropped":…}.
nlohmann::json CaptureStatus(StreamClient& s) {
  s.Send("{\"cmd\":\"status\"}\n");
  return s.Next("STATUS")["outputs"]["capture"];
}

// Polls STATUS until the capture's state starts with `prefix` (or `seconds` pass).
nlohmann::json AwaitCapture(StreamClient& s, const std::string& prefix, double seconds) {
  nlohmann::json c;
  const auto end =
      std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  while (std::chrono::steady_clock::now() < end) {
    c = CaptureStatus(s);
    if (c.value("state", "").rfind(prefix, 0) == 0) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  return c;
}

// The capture on a full disk (docs/daemon.md#a-full-disk): a 3 MB tmpfs at 2000 Hz.
// STATUS says "failing: <why>" with a count of the records lost, the log says it
// once (not once per write), memory stays bounded, and once space returns the
// capture is "ok" again in a new file whose first block marks the hole.
TEST_F(DaemonTest, AFullDiskFailsTheCaptureVisiblyAndItResumesWhenSpaceReturns) {
  testing::Tmpfs disk(state_, "3m");
  if (!disk.ok()) GTEST_SKIP() << "cannot mount a tmpfs here: " << disk.error();
  std::string cfg = *formats::ReadFile((tmp_.path() / "rig.toml").string());
  cfg.replace(cfg.find("rate_hz = 200"), 13, "rate_hz = 2000");
  std::ofstream(tmp_.path() / "rig.toml") << cfg;
  Daemon d(tmp_.path() / "rig.toml", tmp_.path() / "log.txt");
  const int port = d.Port();
  ASSERT_GT(port, 0) << d.Log();
  StreamClient s(port);
  ASSERT_EQ(AwaitCapture(s, "ok", 5)["state"], "ok") << d.Log();
  const long rss0 = d.RssKb();
  EXPECT_GT(disk.Fill(), 0u);
  const nlohmann::json failing = AwaitCapture(s, "failing: ", 15);
  ASSERT_THAT(failing.value("state", ""), HasSubstr("No space left on device"))
      << d.Log();
  long rss_max = rss0;
  for (int k = 0; k < 50; ++k) {  // 5 s of failing: each retry fails again
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    rss_max = std::max(rss_max, d.RssKb());
  }
  const nlohmann::json later = CaptureStatus(s);
  EXPECT_THAT(later.value("state", ""), HasSubstr("failing: "));
  EXPECT_GT(later["dropped"].get<uint64_t>(), failing["dropped"].get<uint64_t>());
  EXPECT_LT(rss_max - rss0, 20 * 1024) << "kB";
  const std::string log = d.Log();
  const std::regex full("capture: [^\n]*No space");
  const auto lines = std::distance(std::sregex_iterator(log.begin(), log.end(), full),
                                   std::sregex_iterator());
  EXPECT_EQ(lines, 1) << log;  // a minute's worth of errors, said once
  disk.Free();
  const nlohmann::json ok = AwaitCapture(s, "ok", 10);
  ASSERT_EQ(ok["state"], "ok") << d.Log();
  EXPECT_GE(ok["dropped"].get<uint64_t>(), later["dropped"].get<uint64_t>());
  EXPECT_THAT(d.Log(), HasSubstr("capture: resumed in "));
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));  // a flush or two
  d.Signal(SIGTERM);
  ASSERT_EQ(d.Wait(5.0), 0);
  // The newest capture: records again, the first block marking what was lost.
  fs::path newest;
  for (const auto& f : fs::directory_iterator(state_ / "captures"))
    if (newest.empty() || f.last_write_time() > fs::last_write_time(newest))
      newest = f.path();
  auto r = capture::CaptureReader::Open(newest.string());
  ASSERT_TRUE(r) << r.error();
  std::optional<capture::Record> first;
  uint64_t frames = 0;
  while (auto rec = (*r)->Next()) {
    if (rec->type != capture::RecordType::kAdcBlock) continue;
    if (!first) first = rec;
    frames += rec->adc.frames();
  }
  ASSERT_TRUE(first);
  EXPECT_TRUE(first->adc.gap_before);
  EXPECT_THAT(first->adc.gap_reason, HasSubstr("capture lost "));
  EXPECT_THAT(first->adc.gap_reason, HasSubstr("No space left on device"));
  EXPECT_GT(frames, 2000u);  // over a second of frames written again
}

TEST_F(DaemonTest, ABadConfigIsRefusedWithEveryProblem) {
  std::ofstream(tmp_.path() / "bad.toml")
      << "[adc]\ndriver = \"usb3\"\n[stream]\nlisten = \"x\"\n";
  auto r = testing::RunCommand(
      std::string("'") + TENSORCALD + "' --check-config bad.toml", tmp_.path());
  EXPECT_EQ(r.code, 1);
  EXPECT_THAT(r.err, HasSubstr("bad.toml:2: adc.driver: unknown driver 'usb3'"));
  EXPECT_THAT(r.err, HasSubstr("bad.toml:4: stream.listen: expected ADDRESS:PORT"));
  Daemon d(tmp_.path() / "bad.toml", tmp_.path() / "log.txt");
  EXPECT_EQ(d.Wait(5), 1);
  EXPECT_THAT(d.Log(), HasSubstr("adc.driver: unknown driver 'usb3'"));
  r = testing::RunCommand(std::string("'") + TENSORCALD +
                          "' --check-config " TENSORCAL_SOURCE_DIR
                          "/config/tensorcal.toml");
  EXPECT_EQ(r.code, 0) << r.err;
}

}  // namespace
}  // namespace tensorcal
