// A calibration session that cannot write its files fails, and says why: on the
// stream (SESSION, STATUS), in session.json when it can still be written, and
// the daemon keeps streaming. Through a real tensorcald on the simulated rig.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sys/mount.h>

#include <fstream>

#include "formats/atomic_file.h"
#include "tests/daemon_runner.h"
#include "tests/temp_dir.h"

namespace tensorcal {
namespace {

using testing::Daemon;
using ::testing::HasSubstr;
using testing::Stream;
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
  static nlohmann::json End(Stream& s) {
    for (int k = 0; k < 200; ++k) {
      nlohmann::json j = s.Next("SESSION");
      if (j.is_null() || j["state"] != "posture") return j;
    }
    return nlohmann::json();
  }
  // STATUS's session, once it has left "running" (the daemon copies it every 0.2 s).
  static std::string SessionStatus(Stream& s) {
    std::string state;
    for (int k = 0; k < 50; ++k) {
      s.Send("{\"cmd\":\"status\"}\n");
      state = s.Next("STATUS").value("session", "");
      if (state.rfind("running", 0) != 0) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
    }
    return state;
  }
  // Starts the daemon and connects to its stream.
  void Start() {
    d_ = std::make_unique<Daemon>(tmp_.path() / "rig.toml", tmp_.path() / "log.txt");
    const int port = d_->Port();
    ASSERT_GT(port, 0) << d_->Log();
    s_ = std::make_unique<Stream>(port);
  }
  // The daemon still streams, and stops cleanly.
  void StreamsOnAndStops() {
    EXPECT_FALSE(s_->Next("TENSOR").is_null());
    d_->Signal(SIGTERM);
    EXPECT_EQ(d_->Wait(5.0), 0);
  }
  testing::TempDir tmp_{"session"};
  fs::path state_ = tmp_.path() / "state";
  std::unique_ptr<Daemon> d_;
  std::unique_ptr<Stream> s_;
};

// postures.csv cannot be replaced (a folder stands in its place): the first
// posture's write fails, and so does the session, with the file and the reason.
TEST_F(SessionTest, AFileThatCannotBeWrittenFailsTheSessionWithItsReason) {
  fs::create_directories(state_ / "sessions" / "blocked" / "postures.csv");
  WriteConfig("blocked");
  ASSERT_NO_FATAL_FAILURE(Start());
  Daemon& d = *d_;
  Stream& s = *s_;
  const nlohmann::json end = End(s);
  ASSERT_FALSE(end.is_null()) << d.Log();
  EXPECT_EQ(end["state"], "failed");
  EXPECT_THAT(end.value("reason", ""),
              HasSubstr("postures.csv: cannot open: Is a directory"));
  const nlohmann::json js = SessionJson("blocked");
  EXPECT_EQ(js["state"], "failed");
  EXPECT_EQ(js["reason"], end["reason"]);
  EXPECT_THAT(SessionStatus(s), HasSubstr("failed: "));
  EXPECT_THAT(d.Log(), HasSubstr("session blocked failed: "));
  StreamsOnAndStops();
}

// A full disk: a 1 MB tmpfs holds the state folder, and is filled once the
// session has begun. Skipped where tmpfs cannot be mounted.
TEST_F(SessionTest, AFullDiskFailsTheSessionAndItIsPublished) {
  fs::create_directories(state_);
  if (mount("tmpfs", state_.c_str(), "tmpfs", 0, "size=1m") != 0)
    GTEST_SKIP() << "cannot mount a tmpfs here: " << std::strerror(errno);
  struct Unmount {
    fs::path p;
    ~Unmount() { umount2(p.c_str(), MNT_DETACH); }
  } unmount{state_};
  WriteConfig("full");
  ASSERT_NO_FATAL_FAILURE(Start());
  Daemon& d = *d_;
  Stream& s = *s_;
  ASSERT_EQ(s.Next("SESSION")["state"], "posture") << d.Log();
  {  // fill it
    std::ofstream fill(state_ / "filler", std::ios::binary);
    const std::string mb(1 << 16, 'x');
    for (int k = 0; k < 64 && fill; ++k) fill << mb;
  }
  const nlohmann::json end = End(s);
  ASSERT_FALSE(end.is_null()) << d.Log();
  EXPECT_EQ(end["state"], "failed");
  EXPECT_THAT(end.value("reason", ""), HasSubstr("No space left on device"));
  EXPECT_THAT(SessionStatus(s), HasSubstr("No space left"));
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
  Stream& s = *s_;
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
  Stream& s = *s_;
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
