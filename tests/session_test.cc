// A calibration session that cannot write its files fails, and says why: on the
// stream (SESSION, STATUS), in session.json when it can still be written, and
// the daemon keeps streaming. Through a real tensorcald on the simulated rig.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <fstream>

#include "formats/atomic_file.h"
#include "tests/daemon_runner.h"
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
                   const std::string& sampler = "") {
    std::ofstream(tmp_.path() / "rig.toml")
        << "[daemon]\nstate_dir = \"" << state_.string() << "\"\n"
        << "[adc]\ndriver = \"sim\"\nrate_hz = 200\n"
        << "[platform]\ndriver = \"sim\"\nendpoint = \"tcp://127.0.0.1:0\"\n"
        << platform << "[tmi]\ndriver = \"sim\"\n"
        << "[stream]\nlisten = \"127.0.0.1:0\"\noutput_rate_hz = 20\n"
        << "[capture]\nenabled = false\n"
        << "[sampler]\nwindow_s = 0.5\nstill_hold_s = 0.2\nmove_timeout_s = 20\n"
        << sampler << "[calibration]\nsession = \"" << session
        << "\"\nplan = \"random:20\"\n";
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
  // the daemon said so: wait for it (and read a missing key as "").
  nlohmann::json js = SessionJson(name);
  for (int k = 0; k < 300 && js.value("state", "") != "failed"; ++k) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    js = SessionJson(name);
  }
  EXPECT_EQ(js.value("state", ""), "failed");
  EXPECT_THAT(js.value("reason", ""), HasSubstr(file + ": cannot open: Is a directory"));
  if (!at_start) {
    EXPECT_EQ(js.value("reason", ""), end.value("reason", ""));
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

// Issue 10, item 12: the platform stops answering for 6 s mid-session; with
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

}  // namespace
}  // namespace tensorcal
