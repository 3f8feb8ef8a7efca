// A calibration session that cannot write its files fails, and says why: on the
// stream (SESSION, STATUS), in session.json when it can still be written, and
// the daemon keeps streaming. Through a real tensorcald on the simulated rig.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <fstream>

#include "calib/calibrate.h"
#include "formats/atomic_file.h"
#include "formats/calibration_json.h"
#include "formats/posture_csv.h"
#include "tests/daemon_runner.h"
#include "tests/session_files.h"
#include "tests/sim_helpers.h"
#include "tests/temp_dir.h"
#include "tests/tmpfs.h"

namespace tensorcal {
namespace {

using testing::Daemon;
using ::testing::HasSubstr;
using testing::StreamClient;
namespace fs = std::filesystem;

class SessionTest : public ::testing::Test {
 protected:
  void WriteConfig(const std::string& session, const std::string& platform = "",
                   const std::string& sampler = "", const std::string& calibration = "") {
    std::ofstream(tmp_.path() / "rig.toml")
        << "[daemon]\nstate_dir = \"" << state_.string() << "\"\n"
        << "[adc]\ndriver = \"sim\"\nrate_hz = 200\n"
        << "[platform]\ndriver = \"sim\"\nendpoint = \"tcp://127.0.0.1:0\"\n"
        << platform << "[tmi]\ndriver = \"sim\"\n"
        << "[stream]\nlisten = \"127.0.0.1:0\"\noutput_rate_hz = 20\n"
        << "[capture]\nenabled = false\n"
        << "[sampler]\nwindow_s = 0.5\nstill_hold_s = 0.2\nmove_timeout_s = 20\n"
        << sampler << "[calibration]\nsession = \"" << session << "\"\nplan = \"" << plan_
        << "\"\n"
        << calibration;
  }
  nlohmann::json SessionJson(const std::string& name) {
    auto t = formats::ReadFile((state_ / "sessions" / name / "session.json").string());
    nlohmann::json j = t ? nlohmann::json::parse(*t, nullptr, false) : nlohmann::json();
    return j.is_object() ? j : nlohmann::json::object();
  }
  // The SESSION line that ends the session (state failed or done).
  static nlohmann::json End(StreamClient& s) {
    for (int k = 0; k < 200; ++k) {
      nlohmann::json j = s.Next("SESSION");
      if (j.is_null() || j["state"] != "posture") return j;
    }
    return nlohmann::json();
  }
  // STATUS's session, once it has left "running" (the daemon copies it every 0.2 s).
  static std::string SessionStatus(StreamClient& s) {
    std::string state;
    for (int k = 0; k < 50; ++k) {
      s.Send("{\"cmd\":\"status\"}\n");
      const nlohmann::json st = s.Next("STATUS");
      if (st.is_null()) return "(no STATUS)";
      state = st.value("session", "");
      // "idle" until the daemon copies the state of a session that ended at once
      if (state.rfind("running", 0) != 0 && state != "idle") break;
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    return state;
  }
  // Starts the daemon and connects to its stream.
  void Start() {
    d_ = std::make_unique<Daemon>(tmp_.path() / "rig.toml", tmp_.path() / "log.txt");
    const int port = d_->Port();
    ASSERT_GT(port, 0) << d_->Log();
    s_ = std::make_unique<StreamClient>(port);
  }
  void ExpectABlockedFileFails(const std::string& name, const std::string& file);
  // The daemon still streams, and stops cleanly.
  void StreamsOnAndStops() {
    EXPECT_FALSE(s_->Next("TENSOR").is_null());
    d_->Signal(SIGTERM);
    EXPECT_EQ(d_->Wait(5.0), 0);
  }
  testing::TempDir tmp_{"session"};
  fs::path state_ = tmp_.path() / "state";
  std::string plan_ = "random:20";  // [calibration] plan of WriteConfig
  std::unique_ptr<Daemon> d_;
  std::unique_ptr<StreamClient> s_;
};

// A folder stands where session `name` writes `file`: the session fails with
// the file and the reason, said on the stream, in STATUS, in session.json and
// the log, and the daemon streams on.
void SessionTest::ExpectABlockedFileFails(const std::string& name,
                                          const std::string& file) {
  fs::create_directories(state_ / "sessions" / name / file);
  WriteConfig(name);
  ASSERT_NO_FATAL_FAILURE(Start());
  Daemon& d = *d_;
  StreamClient& s = *s_;
  // A session that fails at its first write (log.txt, at the start) may end
  // before this client connects: its SESSION line is then gone, and STATUS,
  // which every client gets, is where the stream says it.
  const bool at_start = file == "log.txt";
  const nlohmann::json end = at_start ? nlohmann::json() : End(s);
  if (!at_start) {
    ASSERT_FALSE(end.is_null()) << d.Log();
    EXPECT_EQ(end["state"], "failed");
  }
  // The session thread writes session.json when it has failed, maybe after
  // the daemon said so: wait for it. A file caught mid-write parses as no
  // object, and reads as "" here rather than throwing.
  auto text_of = [](const nlohmann::json& j, const char* key) {
    return j.is_object() && j.contains(key) && j[key].is_string()
               ? j[key].get<std::string>()
               : std::string();
  };
  nlohmann::json js = SessionJson(name);
  for (int k = 0; k < 300 && text_of(js, "state") != "failed"; ++k) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    js = SessionJson(name);
  }
  EXPECT_EQ(text_of(js, "state"), "failed") << d.Log();
  EXPECT_THAT(text_of(js, "reason"), HasSubstr(file + ": cannot open: Is a directory"));
  if (!at_start) {
    EXPECT_EQ(text_of(js, "reason"), end.value("reason", ""));
  }
  EXPECT_THAT(SessionStatus(s), HasSubstr("failed: "));
  EXPECT_THAT(d.Log(), HasSubstr("session " + name + " failed: "));
  StreamsOnAndStops();
}

// postures.csv cannot be replaced: the first posture's write fails.
TEST_F(SessionTest, AFileThatCannotBeWrittenFailsTheSessionWithItsReason) {
  ExpectABlockedFileFails("blocked", "postures.csv");
}

// log.txt cannot be appended to: every line the session logs is a write,
// checked like the others (the first is at the start).
TEST_F(SessionTest, ALogThatCannotBeWrittenFailsTheSession) {
  ExpectABlockedFileFails("mute", "log.txt");
}

// A full disk: a 1 MB tmpfs holds the state folder, and is filled once the
// session has begun. The failure is published at once, and kept in
// session.json as soon as the space comes back. Skipped where tmpfs cannot be
// mounted.
TEST_F(SessionTest, AFullDiskFailsTheSessionAndItIsPublished) {
  testing::Tmpfs disk(state_, "1m");
  if (!disk.ok()) GTEST_SKIP() << "cannot mount a tmpfs here: " << disk.error();
  WriteConfig("full");
  ASSERT_NO_FATAL_FAILURE(Start());
  Daemon& d = *d_;
  StreamClient& s = *s_;
  ASSERT_EQ(s.Next("SESSION")["state"], "posture") << d.Log();
  EXPECT_GT(disk.Fill(), 0u);
  const nlohmann::json end = End(s);
  ASSERT_FALSE(end.is_null()) << d.Log();
  EXPECT_EQ(end["state"], "failed");
  EXPECT_THAT(end.value("reason", ""), HasSubstr("No space left on device"));
  EXPECT_THAT(SessionStatus(s), HasSubstr("No space left"));
  EXPECT_EQ(SessionJson("full").value("state", ""), "running");  // it cannot say yet
  disk.Free();
  nlohmann::json js = nlohmann::json::object();
  for (int k = 0; k < 100 && js.value("state", "") != "failed"; ++k) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    js = SessionJson("full");
  }
  EXPECT_EQ(js.value("state", ""), "failed") << d.Log();
  EXPECT_EQ(js["reason"], end["reason"]);
  StreamsOnAndStops();
}

// The platform stops answering for 6 s mid-session; with
// outage_s = 30 the session waits, resumes by itself and keeps every posture.
TEST_F(SessionTest, ASessionWaitsOutAPlatformOutageAndResumes) {
  WriteConfig(
      "outage",
      "sim_silent_after_s = 4\nsim_silent_for_s = 6\ntimeout_ms = 200\nretries = 1\n",
      "outage_s = 30\n");
  ASSERT_NO_FATAL_FAILURE(Start());
  Daemon& d = *d_;
  StreamClient& s = *s_;
  const nlohmann::json end = End(s);
  ASSERT_FALSE(end.is_null()) << d.Log();
  const nlohmann::json js = SessionJson("outage");
  EXPECT_FALSE(js.contains("reason")) << js.dump();
  EXPECT_TRUE(js["dropped"].empty()) << js.dump();
  EXPECT_EQ(js["postures_kept"], js["postures_planned"]);
  EXPECT_THAT(d.Log(), HasSubstr("trying again for up to 30 s"));
  EXPECT_THAT(d.Log(), HasSubstr("the platform answers again"));
  StreamsOnAndStops();
}

// Beyond outage_s the session ends, named by the outage, and the daemon streams on.
TEST_F(SessionTest, AnOutageLongerThanOutageSFailsTheSessionWithItsReason) {
  WriteConfig("lost", "sim_silent_after_s = 3\ntimeout_ms = 200\nretries = 1\n",
              "outage_s = 3\n");
  ASSERT_NO_FATAL_FAILURE(Start());
  Daemon& d = *d_;
  StreamClient& s = *s_;
  const nlohmann::json end = End(s);
  ASSERT_FALSE(end.is_null()) << d.Log();
  EXPECT_EQ(end["state"], "failed");
  EXPECT_THAT(
      end.value("reason", ""),
      HasSubstr("the platform was unreachable for more than 3 s: platform tcp://"));
  EXPECT_EQ(SessionJson("lost")["reason"], end["reason"]);
  StreamsOnAndStops();
}

// Temperatures through a forked tensorcald: the simulated heads warm by 1 °C/s
// (adc.sim_scenario's [temperature] ramp, head 4 1 °C above head 1) and the
// card's channels 12..15 carry their temperatures. The session's postures carry
// each head's temperature, tracking the ramp; its calibration fits the
// temperature model over the span; TENSOR lines carry temp_C and the error that
// model is predicted to make there, and once the heads warm past the calibrated
// range to where that error exceeds the limit, temp_out_of_range.
TEST_F(SessionTest, ASessionOverATemperatureRampFitsTheTemperatureModel) {
  const fs::path scen = tmp_.path() / "ramp.toml";
  std::ofstream(scen) << "presets = \"paper\"\n"
                         "[temperature]\nreference_C = 20\nstart_C = 5\n"
                         "ramp_C_per_h = 3600\nhead_offset_C = [0, 0.5, -0.5, 1]\n"
                      << testing::kHeadDriftToml;
  std::ofstream(tmp_.path() / "rig.toml")
      << "[daemon]\nstate_dir = \"" << state_.string() << "\"\n"
      << "[adc]\ndriver = \"sim\"\nrate_hz = 200\nlast_channel = 15\nsim_scenario = \""
      << scen.string() << "\"\n"
      << "[temperature]\nsource = \"adc\"\nchannels = [12, 13, 14, 15]\n"
      << "c_per_v = 100\nsmooth_s = 0.1\nmargin_C = 8\nmax_predicted_error_nT = 0.5\n"
      << "[platform]\ndriver = \"sim\"\nendpoint = \"tcp://127.0.0.1:0\"\n"
      << "[tmi]\ndriver = \"sim\"\n"
      << "[stream]\nlisten = \"127.0.0.1:0\"\noutput_rate_hz = 20\n"
      << "[capture]\nenabled = false\n"
      << "[sampler]\nwindow_s = 0.5\nstill_hold_s = 0.2\nmove_timeout_s = 20\n"
      << "[calibration]\nsession = \"warm\"\nplan = \"random:20\"\n";
  ASSERT_NO_FATAL_FAILURE(Start());
  Daemon& d = *d_;
  StreamClient& s = *s_;
  const nlohmann::json end = End(s);
  ASSERT_FALSE(end.is_null()) << d.Log();
  const nlohmann::json js = SessionJson("warm");
  ASSERT_EQ(end["state"], "done") << js.dump(1) << d.Log();

  // postures.csv: every head's temperature, rising with the ramp (1 °C per
  // second of the posture's time) and offset as the profile has it.
  auto csv =
      formats::ReadPostureCsv((state_ / "sessions" / "warm" / "postures.csv").string());
  ASSERT_TRUE(csv) << csv.error();
  const calib::PostureSet& ps = csv->postures;
  ASSERT_GE(ps.size(), 18u);
  double st = 0, sT = 0, stt = 0, stT = 0;
  for (const calib::Posture& p : ps) {
    ASSERT_TRUE(p.head_temp_c) << "posture " << p.id;
    const auto& h = *p.head_temp_c;
    EXPECT_NEAR(h[1] - h[0], 0.5, 0.05) << "posture " << p.id;
    EXPECT_NEAR(h[2] - h[0], -0.5, 0.05) << "posture " << p.id;
    EXPECT_NEAR(h[3] - h[0], 1.0, 0.05) << "posture " << p.id;
    st += p.time_s, sT += h[0], stt += p.time_s * p.time_s, stT += p.time_s * h[0];
  }
  const double n = static_cast<double>(ps.size());
  const double slope = (n * stT - st * sT) / (n * stt - st * st);
  EXPECT_NEAR(slope, 1.0, 0.05) << "°C per second of the session";
  const double span = ps.back().head_temp_c->at(0) - ps.front().head_temp_c->at(0);
  EXPECT_GT(span, 10.0);

  // The calibration fitted the temperature model over that span.
  ASSERT_TRUE(js.contains("temperature")) << js.dump(1);
  EXPECT_EQ(js["temperature"]["model"], "fitted") << js.dump(1);
  auto cal = formats::ReadCalibrationJson(
      (state_ / "sessions" / "warm" / "calibration.json").string());
  ASSERT_TRUE(cal) << cal.error();
  ASSERT_TRUE(cal->cal.temperature);
  const calib::TemperatureModel& tm = *cal->cal.temperature;
  EXPECT_EQ(tm.source, calib::TemperatureModel::Source::kFitted);
  EXPECT_NEAR(tm.max_C - tm.min_C, span + 1.5, 1.0);  // heads from −0.5 to +1
  EXPECT_NEAR(cal->cal.sensors[0].params.temp.scale_per_C.x(), 30e-6, 10e-6);
  EXPECT_NEAR(cal->cal.sensors[3].params.temp.bias_nT_per_C.x(), 1.0, 0.5);
  EXPECT_EQ(js["verdict"], "pass") << js.dump(1);

  // The stream: temp_C on every TENSOR line, and with the calibration in force
  // its predicted error at the heads' temperatures (the heads are the mean −0.75
  // … +0.75 °C) and the flag where a head is beyond the calibrated range with a
  // predicted error over 0.5 nT; the margin (8 °C) is for models without σ.
  const calib::TemperatureErrorModel model(cal->cal);
  ASSERT_TRUE(model.has_prediction());
  const std::array<double, calib::kSensors> offset = {-0.25, 0.25, -0.75, 0.75};
  bool was_in = false, flagged = false;
  for (int k = 0; k < 600 && !flagged; ++k) {
    const nlohmann::json t = s.Next("TENSOR");
    ASSERT_FALSE(t.is_null()) << d.Log();
    ASSERT_TRUE(t.contains("temp_C")) << t.dump();
    if (t.value("calibration", "").empty()) continue;  // before the switch
    ASSERT_TRUE(t.contains("temp_predicted_error_nT")) << t.dump();
    const double mean = t["temp_C"].get<double>(), hottest = mean + 0.75;
    double predicted = 0;
    for (int n = 0; n < calib::kSensors; ++n) {
      predicted = std::max(predicted,
                           model.Predicted(n, mean + offset[n], t["tmi"].get<double>()));
    }
    EXPECT_NEAR(t["temp_predicted_error_nT"].get<double>(), predicted,
                0.01 + 0.05 * predicted);
    const bool out = t.value("temp_out_of_range", false);
    if (hottest < tm.max_C - 0.3 || predicted < 0.45) {
      EXPECT_FALSE(out) << hottest << " °C, calibrated to " << tm.max_C;
      was_in = was_in || !out;
    } else if (hottest > tm.max_C + 0.3 && predicted > 0.55) {
      EXPECT_TRUE(out) << hottest << " °C, calibrated to " << tm.max_C;
    }
    flagged = out;
  }
  EXPECT_TRUE(was_in) << "no frame inside the range after the switch";
  EXPECT_TRUE(flagged) << "no temp_out_of_range as the heads warmed on";
  StreamsOnAndStops();
}

// [calibration] combine. A session that names an earlier one fits both
// sets of postures (ids 1000000 + its own, 2000000 + the earlier one's), and
// says so in session.json and its calibration.
TEST_F(SessionTest, ASessionCombinesItsPosturesWithThoseOfAnEarlierOne) {
  plan_ = "random:10";  // each alone is the least a calibration takes
  WriteConfig("morning");
  ASSERT_NO_FATAL_FAILURE(Start());
  Daemon& d = *d_;
  StreamClient& s = *s_;
  nlohmann::json end = End(s);
  ASSERT_FALSE(end.is_null()) << d.Log();
  ASSERT_EQ(SessionJson("morning")["postures_kept"], 10) << d.Log();
  WriteConfig("afternoon", "", "", "combine = [\"morning\"]\n");
  d.Signal(SIGHUP);
  end = End(s);
  ASSERT_FALSE(end.is_null()) << d.Log();
  EXPECT_EQ(end["state"], "done") << d.Log();
  const nlohmann::json js = SessionJson("afternoon");
  EXPECT_EQ(js["combine"], nlohmann::json::array({"morning"}));
  EXPECT_FALSE(js.contains("temperature")) << "no temperatures: no temperature model";
  EXPECT_EQ(js["verdict"], "pass") << js.dump(1);
  auto cal = formats::ReadCalibrationJson(
      (state_ / "sessions" / "afternoon" / "calibration.json").string());
  ASSERT_TRUE(cal) << cal.error();
  EXPECT_EQ(cal->cal.postures, 20);  // 10 of each
  auto text =
      formats::ReadFile((state_ / "sessions" / "afternoon" / "postures.csv").string());
  auto morning =
      formats::ReadFile((state_ / "sessions" / "morning" / "postures.csv").string());
  ASSERT_TRUE(text && morning);
  EXPECT_EQ(cal->input_digest, formats::Digest(*text + *morning));
  EXPECT_THAT(
      *formats::ReadFile((state_ / "sessions" / "afternoon" / "log.txt").string()),
      HasSubstr("calibrating 20 postures: 10 of this session, 10 of 1 earlier"));
  StreamsOnAndStops();
}

// A named session --check-config could not refuse (its ids do not fit in a
// combined set) fails the session at its start, with the reason, and the daemon
// streams on.
TEST_F(SessionTest, ACombinedSessionThatCannotBeUsedFailsTheSession) {
  testing::WriteEarlierSession(state_, "old", 1000001);
  WriteConfig("new", "", "", "combine = [\"old\"]\n");
  ASSERT_NO_FATAL_FAILURE(Start());
  const std::string why =
      "calibration.combine: session 'old': posture 1000001: with several posture sets "
      "ids "
      "must be within 0..999999";
  EXPECT_THAT(SessionStatus(*s_), HasSubstr("failed: " + why)) << d_->Log();
  EXPECT_THAT(SessionJson("new").value("reason", ""), HasSubstr(why));
  StreamsOnAndStops();
}

// The same path at one temperature: the postures carry it, but they span less
// than min_temperature_span_C, so the coefficients are held at zero and
// session.json and the log say why.
TEST_F(SessionTest, ASessionAtOneTemperatureSaysWhyItFitsNoTemperatureModel) {
  const fs::path scen = tmp_.path() / "flat.toml";
  std::ofstream(scen) << "presets = \"paper\"\n[temperature]\nreference_C = 20\n"
                         "start_C = 22\nramp_C_per_h = 0\n";
  plan_ = "random:14";
  WriteConfig("flat", "", "", "");
  std::ofstream(tmp_.path() / "rig.toml", std::ios::app)
      << "[temperature]\nsource = \"adc\"\nchannels = [12, 13, 14, 15]\n";
  // [adc] is written first: add its keys by rewriting that table's header.
  std::string text = *formats::ReadFile((tmp_.path() / "rig.toml").string());
  text.replace(text.find("[adc]\n"), 6,
               "[adc]\nlast_channel = 15\nsim_scenario = \"" + scen.string() + "\"\n");
  std::ofstream(tmp_.path() / "rig.toml") << text;
  ASSERT_NO_FATAL_FAILURE(Start());
  const nlohmann::json end = End(*s_);
  ASSERT_FALSE(end.is_null()) << d_->Log();
  const nlohmann::json js = SessionJson("flat");
  ASSERT_TRUE(js.contains("temperature")) << js.dump(1) << d_->Log();
  EXPECT_EQ(js["temperature"]["model"], "held-zero");
  EXPECT_NEAR(js["temperature"]["min_C"].get<double>(), 22, 0.5);
  EXPECT_THAT(js["temperature"].value("why", ""), HasSubstr("min_temperature_span_C"));
  EXPECT_THAT(d_->Log(), HasSubstr("temperature model not fitted"));
  StreamsOnAndStops();
}

// A session interrupted (SIGKILL) while [temperature] was off, then resumed with
// it on: its first postures have no temperatures and the later ones have. The
// calibration cannot fit a temperature model over that, so it is made without
// one, passes, and session.json and the log say why. postures.csv has one set of
// columns for every posture, so it has no temperature columns.
TEST_F(SessionTest,
       ASessionResumedWithTemperaturesOnCalibratesWithoutTheModelAndSaysWhy) {
  const fs::path scen = tmp_.path() / "warm.toml";
  std::ofstream(scen) << "presets = \"paper\"\n[temperature]\nreference_C = 20\n"
                         "start_C = 22\nramp_C_per_h = 0\n";
  plan_ = "random:14";
  WriteConfig("mixed");
  ASSERT_NO_FATAL_FAILURE(Start());
  int kept = 0;  // wait for a few postures, then kill the daemon mid-session
  for (int k = 0; k < 200 && kept < 4; ++k) {
    const nlohmann::json j = s_->Next("SESSION");
    ASSERT_FALSE(j.is_null()) << d_->Log();
    if (j["state"] == "posture") kept = j["posture"].get<int>();
  }
  ASSERT_GE(kept, 4) << d_->Log();
  d_->Signal(SIGKILL);
  d_->Wait(5.0);
  s_.reset();
  WriteConfig("mixed");
  std::string text = *formats::ReadFile((tmp_.path() / "rig.toml").string());
  text.replace(text.find("[adc]\n"), 6,
               "[adc]\nlast_channel = 15\nsim_scenario = \"" + scen.string() + "\"\n");
  std::ofstream(tmp_.path() / "rig.toml")
      << text << "[temperature]\nsource = \"adc\"\nchannels = [12, 13, 14, 15]\n";
  // The first daemon's log says "ready" with its port: gone before the second
  // one starts, so that Start() reads the second one's.
  fs::remove(tmp_.path() / "log.txt");
  ASSERT_NO_FATAL_FAILURE(Start());
  const nlohmann::json end = End(*s_);
  ASSERT_FALSE(end.is_null()) << d_->Log();
  EXPECT_EQ(end["state"], "done") << d_->Log();
  const nlohmann::json js = SessionJson("mixed");
  EXPECT_EQ(js["verdict"], "pass") << js.dump(1);
  ASSERT_TRUE(js.contains("temperature")) << js.dump(1);
  EXPECT_EQ(js["temperature"]["model"], "none");
  EXPECT_THAT(js["temperature"].value("why", ""),
              HasSubstr("postures have no temperature (the first: posture "));
  auto cal = formats::ReadCalibrationJson(
      (state_ / "sessions" / "mixed" / "calibration.json").string());
  ASSERT_TRUE(cal) << cal.error();
  EXPECT_FALSE(cal->cal.temperature.has_value());
  auto set =
      formats::ReadPostureCsv((state_ / "sessions" / "mixed" / "postures.csv").string());
  ASSERT_TRUE(set) << set.error();
  ASSERT_EQ(set->postures.size() + js["dropped"].size(), 14u);
  EXPECT_FALSE(set->postures.front().head_temp_c.has_value());
  EXPECT_FALSE(set->postures.back().head_temp_c.has_value());
  EXPECT_THAT(*formats::ReadFile((state_ / "sessions" / "mixed" / "log.txt").string()),
              HasSubstr("resuming at posture"));
  StreamsOnAndStops();
}

}  // namespace
}  // namespace tensorcal
