// The output table: a sink added by one file and one row (the example of
// docs/extending.md, tests/extending/example_sink.cc) is configured by its own
// [section], checked with its file and line, opened by the daemon, shown in
// STATUS, and given the stream's lines and the calibration in force.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <chrono>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "daemon/config.h"
#include "daemon/daemon.h"
#include "stream_client.h"
#include "temp_dir.h"

namespace tensorcal::daemon {

extern const bool kExampleSinkRegistered;  // tests/extending/example_sink.cc

namespace {

using ::testing::HasSubstr;
using Clock = std::chrono::steady_clock;

std::string Rig(const std::string& state_dir) {
  return "[daemon]\nstate_dir = \"" + state_dir +
         "\"\n[adc]\ndriver = \"sim\"\nrate_hz = 200\n"
         "[platform]\ndriver = \"manual\"\n[tmi]\ndriver = \"sim\"\n"
         "[stream]\nlisten = \"127.0.0.1:0\"\n";
}

TEST(SinkTable, TheExampleRowIsATableRowWithItsKeysAndItsCheck) {
  ASSERT_TRUE(kExampleSinkRegistered);
  EXPECT_EQ(SinkRows().back().name, "example");
  EXPECT_FALSE(RegisterSink(SinkRows().back()));  // the table is fixed once read
  for (const char* key : {"example.enabled", "example.path", "example.class"})
    EXPECT_NE(ConfigKeys().Find(key), nullptr) << key;
  const ConfigCheck bad = CheckConfigText(
      Rig("/tmp") + "[example]\nenabled = true\nclass = \"PLATFORM\"\n", "x.toml");
  EXPECT_THAT(bad.problems, ::testing::ElementsAre(HasSubstr(
                                "x.toml:14: example.class: expected TENSOR, TMI,")));
  const ConfigCheck nopath =
      CheckConfigText(Rig("/tmp") + "[example]\nenabled = true\n", "x.toml");
  ASSERT_EQ(nopath.problems.size(), 1u);
  EXPECT_THAT(nopath.problems[0], HasSubstr("x.toml:12: example.path: needs a path"));
}

// Through the daemon's own path: the TENSOR lines the stream's client read
// are, byte for byte, the first lines the example sink wrote after the
// calibration hook's call at open.
TEST(SinkTable, TheDaemonOpensTheExampleRowAndHandsItTheStreamsLines) {
  testing::TempDir dir("sinktable");
  const std::string cfg = (dir.path() / "t.toml").string();
  const std::string out = (dir.path() / "tensors.ndjson").string();
  std::ofstream(cfg) << Rig(dir.path().string()) << "[example]\nenabled = true\npath = \""
                     << out << "\"\nclass = \"TENSOR\"\n";
  auto d = std::make_unique<Daemon>(cfg);
  ASSERT_TRUE(d->Open());
  testing::StreamClient c(d->port(), 0.02);
  ASSERT_TRUE(c.ok());
  std::vector<std::string> streamed;
  nlohmann::json status;
  bool asked = false;
  for (auto until = Clock::now() + std::chrono::seconds(30);
       Clock::now() < until && status.is_null();) {
    d->Step();
    for (std::string l; !(l = c.Line()).empty();) {
      const nlohmann::json j = nlohmann::json::parse(l);
      if (j["class"] == "TENSOR") streamed.push_back(l);
      if (j["class"] == "STATUS") status = j;
    }
    if (streamed.size() >= 20 && !asked) {
      c.Send("{\"cmd\":\"status\"}\n");
      asked = true;
    }
  }
  ASSERT_FALSE(status.is_null()) << "no STATUS";
  EXPECT_EQ(status["outputs"]["example"]["state"], "ok");
  d.reset();
  std::ifstream in(out);
  std::string first;
  std::getline(in, first);
  EXPECT_EQ(first, "# calibration none");
  std::vector<std::string> written;
  for (std::string l; std::getline(in, l);) written.push_back(l);
  ASSERT_GE(written.size(), streamed.size());
  for (size_t k = 0; k < streamed.size(); ++k)
    ASSERT_EQ(written[k], streamed[k]) << "line " << k;
}

}  // namespace
}  // namespace tensorcal::daemon
