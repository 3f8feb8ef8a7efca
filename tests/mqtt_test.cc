// The MQTT sink against a real mosquitto broker on loopback: order, outages,
// the queue's bound, a slow subscriber, TLS with a CA made here, a bad password,
// and `tensorcal stream --mqtt`.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <fstream>
#include <future>
#include <nlohmann/json.hpp>
#include <set>

#include "cli_runner.h"
#include "daemon/config.h"
#include "daemon/sinks/disk_queue.h"
#include "daemon/sinks/mqtt_sink.h"
#include "mosquitto_broker.h"
#include "rig/lines.h"
#include "temp_dir.h"

namespace tensorcal {
namespace {

using daemon::Line;
using daemon::LineClass;
using daemon::MqttOptions;
using daemon::MqttSink;
using testing::Broker;
using ::testing::HasSubstr;
using testing::Subscriber;
using testing::TempDir;
using testing::WaitFor;

constexpr int64_t kUtc0 = 1797120000LL * 1'000'000'000;  // 2026-12-13T00:00:00Z

std::string TensorJson(uint64_t seq, int64_t utc_ns) {
  rig::TensorFrame f;
  f.utc_ns = utc_ns;
  f.mono_ns = utc_ns - kUtc0;
  f.seq = seq;
  f.calibration = rig::CalibrationId::Of("test");
  return rig::TensorLine(f, 0);
}

// Tensors seq [from, from + n), `step_ns` apart, in blocks of `block`; returns
// the longest Publish() call in seconds.
double PublishTensors(MqttSink& s, uint64_t from, uint64_t n, int64_t step_ns = 1'000'000,
                      size_t block = 10) {
  double longest = 0;
  std::vector<std::string> json;
  std::vector<Line> lines;
  for (uint64_t k = from; k < from + n;) {
    json.clear();
    lines.clear();
    const uint64_t first = k;
    for (; k < from + n && json.size() < block; ++k) {
      json.push_back(TensorJson(k, kUtc0 + static_cast<int64_t>(k) * step_ns));
    }
    for (size_t i = 0; i < json.size(); ++i) {
      lines.push_back({LineClass::kTensor,
                       kUtc0 + static_cast<int64_t>(first + i) * step_ns, json[i]});
    }
    const auto t0 = std::chrono::steady_clock::now();
    s.Publish(lines);
    longest = std::max(
        longest,
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  }
  return longest;
}

MqttOptions OptionsFor(const Broker& b, const TempDir& dir) {
  MqttOptions o;
  o.enabled = true;
  o.broker = "mqtt://127.0.0.1:" + std::to_string(b.port());
  o.rig_id = "r1";
  o.tensor_rate_hz = 0;
  o.state_dir = (dir.path() / "state").string();
  o.reconnect_min_s = 0.2;
  o.reconnect_max_s = 1;
  return o;
}

// The tensors' seq numbers in arrival order.
std::vector<uint64_t> SeqsOf(const Subscriber& s) {
  std::vector<uint64_t> seqs;
  for (const auto& m : s.messages()) {
    if (!m.topic.ends_with("/tensor")) continue;
    seqs.push_back(nlohmann::json::parse(m.payload)["seq"].get<uint64_t>());
  }
  return seqs;
}

// Every seq in [first, last] arrived, the first arrivals in order (a line sent
// again after a lost connection may repeat, never overtake).
void ExpectAllInOrder(const std::vector<uint64_t>& seqs, uint64_t first, uint64_t last) {
  std::set<uint64_t> seen;
  uint64_t next = first;
  for (uint64_t s : seqs) {
    if (seen.insert(s).second) {
      ASSERT_EQ(s, next) << "line " << s << " arrived before line " << next;
      ++next;
    }
  }
  EXPECT_EQ(next, last + 1) << "lines " << next << "…" << last << " never arrived";
}

TEST(MqttOptions, RefusesPlaintextToARemoteHostAndNamesTheKeyAndLine) {
  MqttOptions o;
  std::string why;
  EXPECT_TRUE(o.IsValid(&why)) << why;
  o.broker = "mqtt://camp.example:1883";
  EXPECT_FALSE(o.IsValid(&why));
  EXPECT_THAT(why, HasSubstr("use mqtts://"));
  o.allow_plaintext = true;
  EXPECT_TRUE(o.IsValid(&why)) << why;
  o.broker = "mqtts://[::1]:8883";
  o.cert_file = "/x.pem";
  EXPECT_FALSE(o.IsValid(&why));
  EXPECT_THAT(why, HasSubstr("cert_file and key_file go together"));
  auto a = daemon::ParseBroker("mqtts://[::1]");
  ASSERT_TRUE(a) << a.error();
  EXPECT_TRUE(a->tls && a->loopback() && a->port == 8883);
}

// [mqtt] is read by the daemon's key table, the one reader of the section: each
// problem with its file, line and key; keepalive_s is no key of it.
TEST(MqttOptions, TheDaemonsKeyTableReadsMqttAndNamesTheKeyAndLine) {
  const daemon::ConfigCheck c = daemon::CheckConfigText(
      "[mqtt]\nenabled = true\nbroker = \"mqtt://10.0.0.2:1883\"\nqueue_mb = 8\n"
      "rig_id = 3\nqueue_size = 1\nkeepalive_s = 30\n",
      "mqtt.toml");
  EXPECT_THAT(c.problems, ::testing::UnorderedElementsAre(
                              "mqtt.toml:5: mqtt.rig_id: expected a string",
                              "mqtt.toml:6: mqtt.queue_size: unknown key",
                              "mqtt.toml:7: mqtt.keepalive_s: unknown key"));
  const daemon::ConfigCheck good = daemon::CheckConfigText(
      "[adc]\ndriver = \"sim\"\n[platform]\ndriver = \"sim\"\n"
      "endpoint = \"tcp://127.0.0.1:0\"\n[tmi]\ndriver = \"sim\"\n"
      "[mqtt]\nenabled = true\nqueue_mb = 8\nrig_id = \"rig-3\"\n",
      "good.toml");
  ASSERT_TRUE(good.ok()) << good.problems[0];
  const auto& o = good.config.sinks.Get<MqttOptions>("mqtt");
  EXPECT_TRUE(o.enabled);
  EXPECT_EQ(o.queue_mb, 8);
  EXPECT_EQ(o.rig_id, "rig-3");
  EXPECT_EQ(o.keepalive_s, 30);  // the struct's, not a key
  const daemon::ConfigCheck remote = daemon::CheckConfigText(
      "[adc]\ndriver = \"sim\"\n[platform]\ndriver = \"sim\"\n"
      "endpoint = \"tcp://127.0.0.1:0\"\n[tmi]\ndriver = \"sim\"\n"
      "[mqtt]\nenabled = true\nbroker = \"mqtt://10.0.0.2\"\n",
      "f");
  ASSERT_EQ(remote.problems.size(), 1u);
  EXPECT_THAT(remote.problems[0],
              HasSubstr("f:10: mqtt.broker: broker mqtt://10.0.0.2 is not on loopback"));
}

TEST(DiskQueue, KeepsOrderAcrossSegmentsAndReopensAfterATornWrite) {
  TempDir dir("mqtt");
  daemon::DiskQueueOptions o;
  o.dir = (dir.path() / "q").string();
  o.max_bytes = 1 << 20;
  o.segment_bytes = 4096;
  {
    auto q = daemon::DiskQueue::Open(o);
    ASSERT_TRUE(q) << q.error();
    for (int k = 0; k < 100; ++k)
      ASSERT_TRUE((*q)->Append("record " + std::to_string(k)));
    EXPECT_GT((*q)->staged(), 0u);  // appends are batched: not all written yet
    daemon::DiskQueue::Record r;
    for (int k = 0; k < 30; ++k) {
      ASSERT_TRUE((*q)->Next(&r));
      EXPECT_EQ(r.payload, "record " + std::to_string(k));
      EXPECT_EQ((*q)->staged(), 0u) << "a record was handed out before it was written";
      (*q)->Ack(r.pos);
    }
    EXPECT_EQ((*q)->records(), 70u);
  }
  // A torn record at the end of the newest segment, as a power cut leaves it.
  std::filesystem::path newest;
  for (const auto& e : std::filesystem::directory_iterator(o.dir)) {
    if (e.path().extension() == ".seg" && e.path() > newest) newest = e.path();
  }
  std::ofstream(newest, std::ios::app) << "\x40\x00\x00\x00garbage";
  auto q = daemon::DiskQueue::Open(o);
  ASSERT_TRUE(q) << q.error();
  EXPECT_EQ((*q)->corrupt(), 1u);
  EXPECT_EQ((*q)->records(), 70u);
  daemon::DiskQueue::Record r;
  for (int k = 30; k < 100; ++k) {
    ASSERT_TRUE((*q)->Next(&r));
    ASSERT_EQ(r.payload, "record " + std::to_string(k));
  }
  EXPECT_FALSE((*q)->Next(&r));
}

TEST(MqttSink, LinesArriveInOrderOnTheirTopicsDecimatedAndRetained) {
  TempDir dir("mqtt");
  Broker broker(dir.path());
  ASSERT_TRUE(broker.Start());
  Subscriber sub(broker.port(), "tensorcal/r1/#");
  ASSERT_TRUE(sub.WaitSubscribed());
  MqttOptions o = OptionsFor(broker, dir);
  o.tensor_rate_hz = 100;  // of tensors 1 ms apart: every tenth
  auto sink = MqttSink::Start(o);
  ASSERT_TRUE(sink) << sink.error();
  ASSERT_TRUE(WaitFor([&] { return (*sink)->connected(); }, 10));
  const std::string status = R"({"class":"STATUS","session":"idle"})";
  const std::string tmi = R"({"class":"TMI","field":48484.12})";
  const std::string version = R"({"class":"VERSION"})";
  const Line extra[] = {{LineClass::kStatus, kUtc0, status},
                        {LineClass::kTmi, kUtc0, tmi},
                        {LineClass::kVersion, kUtc0, version}};
  (*sink)->Publish(extra);
  PublishTensors(**sink, 0, 1000);
  ASSERT_TRUE(WaitFor([&] { return sub.count("/tensor") >= 100; }, 20));
  const std::vector<uint64_t> seqs = SeqsOf(sub);
  ASSERT_EQ(seqs.size(), 100u);
  for (size_t k = 0; k < seqs.size(); ++k) EXPECT_EQ(seqs[k], 10 * k);
  EXPECT_EQ(sub.count("/status"), 1u);
  EXPECT_EQ(sub.count("/tmi"), 1u);
  EXPECT_TRUE((*sink)->Health().ok) << (*sink)->Health().why;

  // A subscriber that comes later still sees the retained status and online.
  Subscriber late(broker.port(), "tensorcal/r1/#", "late");
  ASSERT_TRUE(
      WaitFor([&] { return late.count("/status") == 1 && late.count("/online"); }, 10));
  for (const auto& m : late.messages()) {
    EXPECT_TRUE(m.retained);
    if (m.topic == "tensorcal/r1/status") {
      EXPECT_EQ(m.payload, status);
    } else if (m.topic == "tensorcal/r1/online") {
      EXPECT_THAT(m.payload, HasSubstr("\"online\":true"));
    }
  }
  sink->reset();  // a clean stop says offline itself
  ASSERT_TRUE(WaitFor(
      [&] {
        auto m = late.messages();
        return m.back().topic == "tensorcal/r1/online" &&
               m.back().payload.find("\"online\":false") != std::string::npos;
      },
      10));
}

TEST(MqttSink, TheLastWillMarksALostRigOffline) {
  TempDir dir("mqtt");
  Broker broker(dir.path());
  ASSERT_TRUE(broker.Start());
  const pid_t rig = fork();  // a daemon that dies without a word
  if (rig == 0) {
    auto sink = MqttSink::Start(OptionsFor(broker, dir));
    for (;;) pause();
  }
  auto online = [&](const Subscriber& s, const char* state) {
    auto m = s.messages();
    return !m.empty() && m.back().topic == "tensorcal/r1/online" &&
           m.back().payload.find(state) != std::string::npos;
  };
  Subscriber sub(broker.port(), "tensorcal/r1/online");
  ASSERT_TRUE(WaitFor([&] { return online(sub, "\"online\":true"); }, 20));
  kill(rig, SIGKILL);
  waitpid(rig, nullptr, 0);
  ASSERT_TRUE(WaitFor([&] { return online(sub, "\"online\":false"); }, 20));
  Subscriber later(broker.port(), "tensorcal/r1/online", "later");  // retained
  ASSERT_TRUE(WaitFor([&] { return online(later, "\"online\":false"); }, 20));
}

// The broker away for `outage_s` while the rig publishes 100 lines/s.
void Outage(double outage_s) {
  TempDir dir("mqtt");
  Broker broker(dir.path());
  ASSERT_TRUE(broker.Start());
  Subscriber sub(broker.port(), "tensorcal/r1/#");
  ASSERT_TRUE(sub.WaitSubscribed());
  auto sink = MqttSink::Start(OptionsFor(broker, dir));
  ASSERT_TRUE(sink) << sink.error();
  ASSERT_TRUE(WaitFor([&] { return (*sink)->connected(); }, 10));
  uint64_t seq = 0;
  double longest = 0;
  auto run_for = [&](double seconds) {
    const auto end =
        std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
    while (std::chrono::steady_clock::now() < end) {
      longest = std::max(longest, PublishTensors(**sink, seq, 1, 10'000'000));
      ++seq;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
  };
  run_for(1);
  broker.Stop();
  run_for(outage_s);
  EXPECT_FALSE((*sink)->Health().ok);
  EXPECT_THAT((*sink)->Health().why, HasSubstr("lines queued on disk"));
  EXPECT_GT((*sink)->queued(), 0u);
  ASSERT_TRUE(broker.Start());
  run_for(1);
  ASSERT_TRUE(WaitFor([&] { return (*sink)->queued() == 0 && (*sink)->connected(); }, 60))
      << (*sink)->Health().why;
  ASSERT_TRUE(WaitFor(
      [&] {
        const std::vector<uint64_t> got = SeqsOf(sub);
        return std::set<uint64_t>(got.begin(), got.end()).size() >= seq;
      },
      60));
  ExpectAllInOrder(SeqsOf(sub), 0, seq - 1);
  EXPECT_TRUE((*sink)->Health().ok) << (*sink)->Health().why;
  EXPECT_EQ((*sink)->Health().dropped, 0u);
  EXPECT_LT(longest, 0.05) << "Publish() blocked";
}

TEST(MqttSink, ABrokerAwayFor30sLosesNothingThatFitsTheQueue) { Outage(30); }

// A broker that knows the subscriber's session, then goes away.
struct AwayBroker {
  explicit AwayBroker(const TempDir& dir) : broker(dir.path()) {
    EXPECT_TRUE(broker.Start());
    {
      Subscriber s(broker.port(), "tensorcal/r1/#");
      EXPECT_TRUE(s.WaitSubscribed());
    }
    broker.Stop();
  }
  Broker broker;
};

TEST(MqttSink, TheQueueLimitDropsTheOldestSegmentsAndSaysHowMany) {
  TempDir dir("mqtt");
  AwayBroker away(dir);
  MqttOptions o = OptionsFor(away.broker, dir);
  o.queue_mb = 0.25;  // 256 KiB: 16 segments of 16 KiB; 5000 lines are ~2.3 MB
  auto sink = MqttSink::Start(o);
  ASSERT_TRUE(sink) << sink.error();
  PublishTensors(**sink, 0, 5000);
  ASSERT_TRUE(
      WaitFor([&] { return (*sink)->queued() + (*sink)->Health().dropped == 5000; }, 20));
  const uint64_t dropped = (*sink)->Health().dropped;
  EXPECT_GT(dropped, 3000u);
  ASSERT_TRUE(away.broker.Start());
  Subscriber sub(away.broker.port(), "tensorcal/r1/#");
  ASSERT_TRUE(WaitFor([&] { return sub.count("/tensor") >= 5000 - dropped; }, 30));
  ExpectAllInOrder(SeqsOf(sub), dropped, 4999);
  ASSERT_TRUE(WaitFor([&] { return sub.count("/dropped") == 1; }, 10));
  for (const auto& m : sub.messages()) {
    if (m.topic.ends_with("/dropped")) {
      EXPECT_EQ(nlohmann::json::parse(m.payload)["lines"].get<uint64_t>(), dropped);
    }
  }
}

TEST(MqttSink, TheQueueSurvivesARestartOfTheDaemon) {
  TempDir dir("mqtt");
  AwayBroker away(dir);
  {
    auto sink = MqttSink::Start(OptionsFor(away.broker, dir));
    ASSERT_TRUE(sink) << sink.error();
    PublishTensors(**sink, 0, 1000);
    ASSERT_TRUE(WaitFor([&] { return (*sink)->queued() == 1000; }, 10));
  }
  ASSERT_TRUE(away.broker.Start());
  Subscriber sub(away.broker.port(), "tensorcal/r1/#");
  auto sink = MqttSink::Start(OptionsFor(away.broker, dir));
  ASSERT_TRUE(sink) << sink.error();
  ASSERT_TRUE(WaitFor([&] { return sub.count("/tensor") >= 1000; }, 30));
  ExpectAllInOrder(SeqsOf(sub), 0, 999);
}

// Killed without a word (no destructor, no fsync) while the broker is away: what
// the sink counted as queued was in the queue's file, and reaches the broker
// in order after the restart. (What a crash may lose is only what was handed
// over after the last round wrote its batch: see mqtt_sink.h.)
TEST(MqttSink, TheQueueSurvivesACrashOfTheDaemon) {
  TempDir dir("mqtt");
  AwayBroker away(dir);
  int ready[2];
  ASSERT_EQ(pipe(ready), 0);
  const pid_t rig = fork();
  if (rig == 0) {
    auto sink = MqttSink::Start(OptionsFor(away.broker, dir));
    if (!sink) _exit(1);
    PublishTensors(**sink, 0, 1000);
    if (!WaitFor([&] { return (*sink)->queued() == 1000; }, 20)) _exit(2);
    const char one = 1;
    if (write(ready[1], &one, 1) != 1) _exit(3);
    for (;;) pause();
  }
  close(ready[1]);
  char got = 0;
  const bool queued = read(ready[0], &got, 1) == 1;  // EOF if the child failed
  close(ready[0]);
  kill(rig, SIGKILL);
  waitpid(rig, nullptr, 0);
  ASSERT_TRUE(queued) << "the rig did not queue its 1000 lines";
  ASSERT_TRUE(away.broker.Start());
  Subscriber sub(away.broker.port(), "tensorcal/r1/#");
  auto sink = MqttSink::Start(OptionsFor(away.broker, dir));
  ASSERT_TRUE(sink) << sink.error();
  ASSERT_TRUE(WaitFor([&] { return sub.count("/tensor") >= 1000; }, 30));
  ExpectAllInOrder(SeqsOf(sub), 0, 999);
}

TEST(MqttSink, ASlowSubscriberDoesNotSlowPublish) {
  TempDir dir("mqtt");
  Broker broker(dir.path());
  ASSERT_TRUE(broker.Start());
  Subscriber slow(broker.port(), "tensorcal/r1/#", "slow",
                  [] { std::this_thread::sleep_for(std::chrono::milliseconds(50)); });
  Subscriber fast(broker.port(), "tensorcal/r1/#", "fast");
  ASSERT_TRUE(slow.WaitSubscribed() && fast.WaitSubscribed());
  auto sink = MqttSink::Start(OptionsFor(broker, dir));
  ASSERT_TRUE(sink) << sink.error();
  ASSERT_TRUE(WaitFor([&] { return (*sink)->connected(); }, 10));
  double longest = 0;
  for (uint64_t k = 0; k < 2000; k += 10) {  // 1 kHz in blocks of 10
    longest = std::max(longest, PublishTensors(**sink, k, 10));
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  ASSERT_TRUE(WaitFor([&] { return fast.count("/tensor") >= 2000; }, 30));
  ExpectAllInOrder(SeqsOf(fast), 0, 1999);
  EXPECT_LT(slow.count("/tensor"), 1000u) << "the slow subscriber was not slow";
  EXPECT_EQ((*sink)->Health().dropped, 0u);
  EXPECT_LT(longest, 0.05) << "Publish() blocked";
}

void Sh(const std::string& cmd, const TempDir& dir) {
  const auto r = testing::RunCommand(cmd, dir.path());
  ASSERT_EQ(r.code, 0) << cmd << ": " << r.all();
}

// A CA, a server certificate for 127.0.0.1/localhost signed by it, and a CA
// that signed nothing of this broker.
void MakeCertificates(const TempDir& dir) {
  const std::string key =
      "openssl req -newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -nodes ";
  Sh(key + "-x509 -days 2 -subj /CN=tensorcal-test-ca -keyout ca.key -out ca.pem", dir);
  Sh(key + "-x509 -days 2 -subj /CN=other-ca -keyout other.key -out other.pem", dir);
  Sh(key + "-subj /CN=localhost -keyout server.key -out server.csr", dir);
  Sh("printf 'subjectAltName=IP:127.0.0.1,DNS:localhost\\n' > ext.cnf && openssl x509 "
     "-req -in server.csr -CA ca.pem -CAkey ca.key -CAcreateserial -days 2 "
     "-extfile ext.cnf -out server.pem",
     dir);
}

TEST(MqttSink, TlsWithATestCaAndAClearErrorForTheWrongOne) {
  TempDir dir("mqtt");
  MakeCertificates(dir);
  const auto p = [&](const char* f) { return (dir.path() / f).string(); };
  Broker broker(dir.path(), {p("ca.pem"), p("server.pem"), p("server.key"), ""});
  ASSERT_TRUE(broker.Start());
  MqttOptions o = OptionsFor(broker, dir);
  o.broker = "mqtts://127.0.0.1:" + std::to_string(broker.port());
  o.ca_file = p("ca.pem");
  {
    auto sink = MqttSink::Start(o);
    ASSERT_TRUE(sink) << sink.error();
    PublishTensors(**sink, 0, 100);
    ASSERT_TRUE(WaitFor([&] { return (*sink)->sent() == 100; }, 20))
        << (*sink)->Health().why;
    EXPECT_TRUE((*sink)->Health().ok) << (*sink)->Health().why;
  }
  o.ca_file = p("other.pem");
  o.state_dir = p("state2");
  auto sink = MqttSink::Start(o);
  ASSERT_TRUE(sink) << sink.error();
  PublishTensors(**sink, 0, 10);
  ASSERT_TRUE(WaitFor(
      [&] {
        return (*sink)->Health().why.find("certificate verify failed") !=
               std::string::npos;
      },
      20))
      << (*sink)->Health().why;
  EXPECT_FALSE((*sink)->connected());
  EXPECT_EQ((*sink)->sent(), 0u);
}

double CpuSeconds() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return static_cast<double>(u.ru_utime.tv_sec + u.ru_stime.tv_sec) +
         1e-6 * static_cast<double>(u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

TEST(MqttSink, ABadPasswordIsAClearErrorRetriedWithoutSpinning) {
  TempDir dir("mqtt");
  const std::string pw = (dir.path() / "passwd").string();
  Sh("mosquitto_passwd -b -c " + pw + " rig secret", dir);
  Broker broker(dir.path(), {"", "", "", pw});
  ASSERT_TRUE(broker.Start());
  MqttOptions o = OptionsFor(broker, dir);
  o.credentials_file = (dir.path() / "cred").string();
  std::ofstream(o.credentials_file) << "rig:wrong\n";
  chmod(o.credentials_file.c_str(), 0644);
  auto refused = MqttSink::Start(o);
  ASSERT_FALSE(refused);
  EXPECT_THAT(refused.error(),
              HasSubstr("may be read by group or others (mode 0644): chmod 600"));
  chmod(o.credentials_file.c_str(), 0600);
  {
    auto sink = MqttSink::Start(o);
    ASSERT_TRUE(sink) << sink.error();
    const double cpu0 = CpuSeconds();
    std::this_thread::sleep_for(std::chrono::seconds(5));
    const double cpu = CpuSeconds() - cpu0;
    EXPECT_FALSE((*sink)->Health().ok);
    EXPECT_THAT((*sink)->Health().why, HasSubstr("refused the connection"));
    EXPECT_THAT((*sink)->Health().why,
                ::testing::ContainsRegex("not authori[sz]ed|bad user"));
    EXPECT_LT(cpu, 0.5) << "retrying a refused password spins";
  }
  std::ofstream(o.credentials_file) << "rig:secret\n";
  auto sink = MqttSink::Start(o);
  ASSERT_TRUE(sink) << sink.error();
  ASSERT_TRUE(WaitFor([&] { return (*sink)->connected(); }, 10)) << (*sink)->Health().why;
}

TEST(MqttSink, TensorcalStreamShowsARemoteRig) {
  TempDir dir("mqtt");
  Broker broker(dir.path());
  ASSERT_TRUE(broker.Start());
  auto sink = MqttSink::Start(OptionsFor(broker, dir));
  ASSERT_TRUE(sink) << sink.error();
  const std::string cal = R"({"class":"CALIBRATION","id":"cal-7","verdict":"pass"})";
  const Line c[] = {{LineClass::kCalibration, kUtc0, cal}};
  (*sink)->Publish(c);  // retained: the viewer sees it when it subscribes
  ASSERT_TRUE(WaitFor([&] { return (*sink)->sent() == 1; }, 10));
  auto viewer = std::async(std::launch::async, [&] {
    return testing::Tensorcal("stream --mqtt 127.0.0.1:" + std::to_string(broker.port()) +
                              " --rig r1 --seconds 6");
  });
  std::this_thread::sleep_for(std::chrono::seconds(2));
  PublishTensors(**sink, 0, 20, 1'000'000'000);
  const auto r = viewer.get();
  EXPECT_EQ(r.code, 0) << r.all();
  EXPECT_THAT(r.out, HasSubstr(R"("id":"cal-7")"));
  EXPECT_THAT(r.out, HasSubstr("2026-12-13T00:00:19.000Z  tmi"));
  EXPECT_EQ(std::count(r.out.begin(), r.out.end(), '\n'), 20 + 2) << r.out;  // + ONLINE
}

}  // namespace
}  // namespace tensorcal
