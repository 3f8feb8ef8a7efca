// The rotation platform: register encoding, and the Modbus driver against the
// simulated platform (a real libmodbus server) over TCP on loopback and RTU over
// a socat pty pair, with the faults a field rig sees.
#include "drivers/platform/platform.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <modbus/modbus.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <random>
#include <thread>

#include "drivers/platform/sim_platform.h"

namespace tensorcal::drivers::platform {
namespace {

using ::testing::HasSubstr;
namespace fs = std::filesystem;

TEST(Registers, AttitudesRoundTripInBothWordOrders) {
  for (bool high_first : {true, false}) {
    RegisterMap m;
    m.high_word_first = high_first;
    const Vec3 a(-179.999, 45.5, 359.25);
    const auto regs = EncodeAttitude(a, m);
    ASSERT_TRUE(regs);
    EXPECT_LT((DecodeAttitude(*regs, m) - a).norm(), 1e-9);
  }
  RegisterMap m;
  const auto regs = EncodeAttitude({-1, 0, 0}, m);  // −1000 millidegrees
  EXPECT_EQ((*regs)[0], 0xffff);
  EXPECT_EQ((*regs)[1], static_cast<uint16_t>(-1000 & 0xffff));
  EXPECT_FALSE(EncodeAttitude({3e6, 0, 0}, m));  // beyond int32 millidegrees
}

TEST(Registers, StateBitsAndFaultCodeDecode) {
  RegisterMap m;
  std::vector<uint16_t> in(m.InputCount(), 0);
  PlatformState s;
  s.attitude_deg = {10, -20, 30};
  s.moving = true;
  s.fault = true;
  s.homed = true;
  s.fault_code = 17;
  EncodeState(s, m, in);
  EXPECT_EQ(in[6], 1 | 4 | 8);
  const PlatformState d = DecodeState(in, m);
  EXPECT_TRUE(d.moving && d.fault && d.homed && !d.in_position);
  EXPECT_EQ(d.fault_code, 17);
  EXPECT_LT((d.attitude_deg - s.attitude_deg).norm(), 1e-9);
  // A short read never reads past the buffer: missing registers decode as 0.
  EXPECT_EQ(DecodeState(std::span(in).first(3), m).fault_code, 0);
  m.status_register = 2;  // overlaps the angles
  std::string why;
  EXPECT_FALSE(m.IsValid(&why));
  EXPECT_THAT(why, HasSubstr("overlap"));
}

class Tcp : public ::testing::Test {
 protected:
  void SetUp() override {
    SimPlatformOptions so;
    so.rate_deg_s = 200;
    so.settle_s = 0.05;
    auto sim = SimPlatform::Create(so);
    ASSERT_TRUE(sim) << sim.error();
    sim_ = std::move(*sim);
    sim_->Start();
    opt_.endpoint = "tcp://127.0.0.1:" + std::to_string(sim_->port());
    opt_.response_timeout_ms = 200;
    opt_.backoff_ms = 20;
    opt_.poll_ms = 10;
  }
  std::unique_ptr<Platform> Open() {
    auto p = OpenModbusPlatform(opt_);
    EXPECT_TRUE(p) << p.error();
    return p ? std::move(*p) : nullptr;
  }
  std::unique_ptr<SimPlatform> sim_;
  PlatformOptions opt_;
};

TEST_F(Tcp, MovesToAPostureAndReportsInPosition) {
  auto p = Open();
  ASSERT_TRUE(p);
  const auto t0 = std::chrono::steady_clock::now();
  ASSERT_TRUE(p->MoveTo({30, -20, 90}));
  Result<PlatformState> st = p->WaitInPosition(5000);
  ASSERT_TRUE(st) << st.error();
  const double took =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_LT((st->attitude_deg - Vec3(30, -20, 90)).norm(), 1e-3);
  EXPECT_TRUE(st->in_position);
  EXPECT_FALSE(st->moving);
  EXPECT_GE(took, 90 / 200.0);  // rate-limited: 90° at 200°/s, plus settling
  EXPECT_LT((sim_->attitude() - Vec3(30, -20, 90)).norm(), 1e-9);
  ASSERT_TRUE(p->Home());
  st = p->WaitInPosition(5000);
  ASSERT_TRUE(st) << st.error();
  EXPECT_TRUE(st->homed);
}

TEST_F(Tcp, ATimeoutNamesTheTargetAndWhereThePlatformIs) {
  auto p = Open();
  ASSERT_TRUE(p);
  ASSERT_TRUE(p->MoveTo({0, 0, 180}));
  const Result<PlatformState> st = p->WaitInPosition(200);
  ASSERT_FALSE(st);
  EXPECT_THAT(st.error(),
              HasSubstr("did not reach (0.000, 0.000, 180.000)° within 0.2 s"));
  EXPECT_THAT(st.error(), HasSubstr("moving (input register 6)"));
}

TEST_F(Tcp, AFaultIsReportedWithItsCode) {
  auto p = Open();
  ASSERT_TRUE(p);
  ASSERT_TRUE(p->MoveTo({10, 0, 0}));
  sim_->SetFault(5);
  const Result<PlatformState> st = p->WaitInPosition(2000);
  ASSERT_FALSE(st);
  EXPECT_THAT(st.error(), HasSubstr(opt_.endpoint + ": fault code 5 (input register 7)"));
}

TEST_F(Tcp, ExceptionRepliesNameTheRegistersAndAreNotRetried) {
  auto p = Open();
  ASSERT_TRUE(p);
  const uint64_t before = sim_->requests();
  sim_->SetException(MODBUS_EXCEPTION_ILLEGAL_DATA_ADDRESS);
  const Status s = p->MoveTo({1, 2, 3});
  ASSERT_FALSE(s);
  EXPECT_THAT(
      s.error(),
      HasSubstr(
          "writing holding registers 0-5: Illegal data address (Modbus exception)"));
  EXPECT_EQ(sim_->requests(), before + 1);
}

TEST_F(Tcp, APlatformThatStopsAnsweringIsRetriedThenReported) {
  auto p = Open();
  ASSERT_TRUE(p);
  sim_->SetSilent(true);
  const auto t0 = std::chrono::steady_clock::now();
  const Result<PlatformState> st = p->Read();
  ASSERT_FALSE(st);
  EXPECT_THAT(st.error(), HasSubstr("reading input registers 0-7"));
  EXPECT_THAT(st.error(), HasSubstr("(after 4 tries)"));
  // 4 timeouts of 200 ms and backoffs of 20, 40, 80 ms.
  EXPECT_GE(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(),
            0.9);
  sim_->SetSilent(false);
  EXPECT_TRUE(p->Read());  // and it recovers once the platform answers again
}

TEST_F(Tcp, ALostConnectionIsReconnected) {
  auto p = Open();
  ASSERT_TRUE(p);
  const int port = sim_->port();
  sim_.reset();  // the platform's controller reboots
  SimPlatformOptions so;
  so.listen = "tcp://127.0.0.1:" + std::to_string(port);
  std::thread restart([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(60));
    auto s = SimPlatform::Create(so);
    ASSERT_TRUE(s) << s.error();
    sim_ = std::move(*s);
    sim_->Start();
  });
  const Result<PlatformState> st = p->Read();
  restart.join();
  EXPECT_TRUE(st) << st.error();
}

TEST(Modbus, ARefusedConnectionNamesTheEndpoint) {
  PlatformOptions o;
  o.endpoint = "tcp://127.0.0.1:1";
  o.retries = 1;
  o.backoff_ms = 1;
  const auto p = OpenModbusPlatform(o);
  ASSERT_FALSE(p);
  EXPECT_THAT(p.error(),
              HasSubstr("platform tcp://127.0.0.1:1: reading input registers 0-7: "
                        "cannot connect: Connection refused (after 2 tries)"));
  o.endpoint = "udp://x";
  EXPECT_THAT(OpenModbusPlatform(o).error(),
              HasSubstr("endpoint must be tcp://HOST:PORT or rtu:"));
}

// RTU over a pair of linked ptys made by socat: the same bytes a USB-RS485
// adapter would carry.
TEST(Rtu, MovesOverASerialLine) {
  if (system("command -v socat >/dev/null 2>&1") != 0)
    GTEST_SKIP() << "socat is not installed";
  const fs::path dir =
      fs::temp_directory_path() / ("tensorcal-rtu-" + std::to_string(getpid()));
  fs::create_directories(dir);
  const std::string a = (dir / "a").string(), b = (dir / "b").string();
  const pid_t pid = fork();
  if (pid == 0) {
    execlp("socat", "socat", ("pty,raw,echo=0,link=" + a).c_str(),
           ("pty,raw,echo=0,link=" + b).c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  for (int k = 0; k < 100 && !(fs::exists(a) && fs::exists(b)); ++k) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  {
    SimPlatformOptions so;
    so.listen = "rtu:" + a;
    so.rate_deg_s = 300;
    so.settle_s = 0.02;
    auto sim = SimPlatform::Create(so);
    ASSERT_TRUE(sim) << sim.error();
    (*sim)->Start();
    PlatformOptions o;
    o.endpoint = "rtu:" + b;
    o.poll_ms = 10;
    auto p = OpenModbusPlatform(o);
    ASSERT_TRUE(p) << p.error();
    ASSERT_TRUE((*p)->MoveTo({-45, 10, 120}));
    const Result<PlatformState> st = (*p)->WaitInPosition(5000);
    ASSERT_TRUE(st) << st.error();
    EXPECT_LT((st->attitude_deg - Vec3(-45, 10, 120)).norm(), 1e-3);
    EXPECT_GT((*sim)->requests(), 3u);
  }
  kill(pid, SIGTERM);
  waitpid(pid, nullptr, 0);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace tensorcal::drivers::platform

#include "drivers/platform/manual_platform.h"

namespace tensorcal::drivers::platform {
namespace {

TEST(Stillness, IsSeenOnlyAfterTheFieldHoldsStillLongEnough) {
  StillnessDetector d({.window = 50, .max_sd_nT = 2.0, .hold_s = 0.5});
  std::mt19937_64 rng(1);
  std::normal_distribution<double> g(0, 0.5);
  double t = 0;
  auto feed = [&](double seconds, auto field) {
    for (const double end = t + seconds; t < end; t += 0.01)
      d.Add(field(t) + Vec3(g(rng), g(rng), g(rng)), t);
  };
  feed(1.0, [](double s) { return Vec3(20000 + 3000 * s, 0, 48000); });  // turning
  EXPECT_FALSE(d.still());
  EXPECT_GT(d.spread(), 100);
  feed(0.6, [](double) {
    return Vec3(23000, 0, 48000);
  });  // stopped: window filling, then holding
  EXPECT_FALSE(d.still());
  feed(0.5, [](double) { return Vec3(23000, 0, 48000); });
  EXPECT_TRUE(d.still());
  EXPECT_LT(d.spread(), 1.0);
  feed(0.1, [](double s) {
    return Vec3(23000 + 500 * std::sin(30 * s), 0, 48000);
  });  // a knock
  EXPECT_FALSE(d.still());
}

TEST(ManualPlatform, TellsTheOperatorAndWaitsForStillness) {
  StillnessDetector d({.window = 20, .max_sd_nT = 2.0, .hold_s = 0.2});
  std::vector<std::string> said;
  auto p = MakeManualPlatform(&d, [&](const std::string& s) { said.push_back(s); });
  ASSERT_TRUE(p->MoveTo({0, 45, 90}));
  ASSERT_EQ(said.size(), 1u);
  EXPECT_THAT(said[0], HasSubstr("turn the cross to roll 0.0°, pitch 45.0°, yaw 90.0°"));
  std::thread feeder([&] {
    double t = 0;
    for (int k = 0; k < 30; ++k, t += 0.01)
      d.Add({20000.0 + 100 * k, 0, 48000}, t);  // moving
    for (int k = 0; k < 60; ++k, t += 0.01) {
      d.Add({23000, 0, 48000}, t);  // held still
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
  });
  const Result<PlatformState> st = p->WaitInPosition(3000);
  feeder.join();
  ASSERT_TRUE(st) << st.error();
  EXPECT_TRUE(st->in_position);
  EXPECT_LT((st->attitude_deg - Vec3(0, 45, 90)).norm(), 1e-12);
  d.Add({99999, 0, 0}, 10);  // and a field that never settles times out, by name
  const Result<PlatformState> late = p->WaitInPosition(100);
  ASSERT_FALSE(late);
  EXPECT_THAT(late.error(),
              HasSubstr("platform manual: the field was not still within 0 s"));
}

}  // namespace
}  // namespace tensorcal::drivers::platform
