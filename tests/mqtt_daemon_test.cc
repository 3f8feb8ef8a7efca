// tensorcald with [mqtt] enabled, against a real mosquitto on loopback: the
// configured rig's tensors (decimated), its retained STATUS and its online flag
// reach a subscriber, as a survey camp would see them.
#include <gtest/gtest.h>
#include <signal.h>

#include <fstream>
#include <nlohmann/json.hpp>

#include "daemon_runner.h"
#include "mosquitto_broker.h"
#include "temp_dir.h"

namespace tensorcal {
namespace {

using testing::Broker;
using testing::Daemon;
using testing::Subscriber;
using testing::TempDir;
using testing::WaitFor;

std::vector<nlohmann::json> Payloads(const Subscriber& s, const std::string& suffix) {
  std::vector<nlohmann::json> out;
  for (const Subscriber::Message& m : s.messages())
    if (m.topic.ends_with(suffix)) out.push_back(nlohmann::json::parse(m.payload));
  return out;
}

TEST(MqttDaemon, ARigPublishesDecimatedTensorsRetainedStatusAndGoesOfflineOnStop) {
  TempDir tmp("mqtt-daemon");
  Broker broker(tmp.path());
  ASSERT_TRUE(broker.Start());
  std::ofstream(tmp.path() / "rig.toml")
      << "[daemon]\nstate_dir = \"" << (tmp.path() / "state").string() << "\"\n"
      << "[adc]\ndriver = \"sim\"\nrate_hz = 200\n"
      << "[platform]\ndriver = \"sim\"\nendpoint = \"tcp://127.0.0.1:0\"\n"
      << "[tmi]\ndriver = \"sim\"\n"
      << "[stream]\nlisten = \"127.0.0.1:0\"\noutput_rate_hz = 20\n"
      << "[mqtt]\nenabled = true\nbroker = \"mqtt://127.0.0.1:" << broker.port()
      << "\"\nrig_id = \"r7\"\ntensor_rate_hz = 5\n";
  Subscriber sub(broker.port(), "tensorcal/r7/#");
  ASSERT_TRUE(sub.WaitSubscribed());
  Daemon d(tmp.path() / "rig.toml", tmp.path() / "log.txt");
  ASSERT_GT(d.Port(), 0) << d.Log();

  ASSERT_TRUE(WaitFor(
      [&] { return sub.count("/tensor") >= 12 && sub.count("/status") >= 1; }, 30))
      << d.Log();
  const std::vector<nlohmann::json> tensors = Payloads(sub, "/tensor");
  for (size_t k = 1; k < tensors.size(); ++k) {
    EXPECT_EQ(tensors[k]["class"], "TENSOR");
    // 20 Hz out of the processor, 5 Hz to the broker: every fourth, in order.
    const int64_t step =
        tensors[k]["seq"].get<int64_t>() - tensors[k - 1]["seq"].get<int64_t>();
    EXPECT_GE(step, 3) << tensors[k].dump();
    EXPECT_LE(step, 5) << tensors[k].dump();
  }
  const nlohmann::json status = Payloads(sub, "/status").back();
  EXPECT_EQ(status["class"], "STATUS");
  EXPECT_TRUE(status["outputs"].contains("mqtt")) << status.dump();
  EXPECT_TRUE(status["outputs"].contains("stream")) << status.dump();

  d.Signal(SIGTERM);
  EXPECT_EQ(d.Wait(10), 0) << d.Log();
  ASSERT_TRUE(WaitFor(
      [&] {
        const auto online = Payloads(sub, "/online");
        return !online.empty() && online.back()["online"] == false;
      },
      10));
  // A new subscriber is told at once, from the retained messages.
  Subscriber late(broker.port(), "tensorcal/r7/status", "late-subscriber");
  ASSERT_TRUE(WaitFor([&] { return late.count("/status") >= 1; }, 10));
}

}  // namespace
}  // namespace tensorcal
