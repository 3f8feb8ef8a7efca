// The magnetometer driver: line parsing and framing, and the serial backend
// reading the simulated instrument through a real pty (termios).
#include "drivers/tmi/tmi.h"

#include <fcntl.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sys/file.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <fstream>
#include <thread>

#include "drivers/tmi/line_parser.h"
#include "drivers/tmi/sim_tmi.h"

namespace tensorcal::drivers::tmi {
namespace {

using ::testing::HasSubstr;

std::unique_ptr<LineParser> Parser(ParserOptions o = {}) {
  Result<std::unique_ptr<LineParser>> p = LineParser::Create(o);
  EXPECT_TRUE(p) << p.error();
  return std::move(*p);
}

TEST(LineParser, ReadsTheGsm19Line) {
  const TmiParse r = Parser()->Parse("115014.0  48484.12 99");
  ASSERT_EQ(r.outcome, ParseOutcome::kReading) << r.why;
  EXPECT_DOUBLE_EQ(r.line.field_nT, 48484.12);
  EXPECT_EQ(r.line.quality, 99);
  EXPECT_DOUBLE_EQ(*r.line.device_time, 11 * 3600 + 50 * 60 + 14.0);
}

TEST(LineParser, DropsLowQualityAndRejectsGarbage) {
  ParserOptions o;
  o.min_quality = 50;
  const auto p = Parser(o);
  EXPECT_EQ(p->Parse("115014.0  48484.12 20").outcome, ParseOutcome::kLowQuality);
  for (const char* bad :
       {"", "115014.0  48484.12", "11501x.0  48484.12 99", "256014.0  48484.12 99",
        "115014.0  4848a.12 99", "115014.0  48484.12 100", "115014.0  nan 99",
        "115014.0  948484.12 99", "hello world foo"}) {
    EXPECT_EQ(p->Parse(bad).outcome, ParseOutcome::kGarbage) << bad;
  }
}

TEST(LineParser, ReadsTheG882Line) {
  ParserOptions o;
  o.format = LineFormat::kG882;
  o.min_quality = 100;
  const auto p = Parser(o);
  const TmiParse r = p->Parse("$52345.123,0547");
  ASSERT_EQ(r.outcome, ParseOutcome::kReading) << r.why;
  EXPECT_DOUBLE_EQ(r.line.field_nT, 52345.123);
  EXPECT_EQ(r.line.quality, 547);
  EXPECT_EQ(p->Parse("$52345.123,0050").outcome, ParseOutcome::kLowQuality);
  EXPECT_EQ(p->Parse("52345.123,0547").outcome, ParseOutcome::kGarbage);
}

TEST(LineParser, ReadsAUserRegexWithNamedFields) {
  ParserOptions o;
  o.format = LineFormat::kRegex;
  o.regex = R"(^T=(?<time>\d{6}) B=(?<field>[0-9.]+)nT Q=(?<quality>\d+)$)";
  const TmiParse r = Parser(o)->Parse("T=120000 B=50123.5nT Q=88");
  ASSERT_EQ(r.outcome, ParseOutcome::kReading) << r.why;
  EXPECT_DOUBLE_EQ(r.line.field_nT, 50123.5);
  EXPECT_EQ(r.line.quality, 88);
  EXPECT_DOUBLE_EQ(*r.line.device_time, 43200);
  o.regex = "(?<field>[0-9.]+";
  Result<std::unique_ptr<LineParser>> bad = LineParser::Create(o);
  ASSERT_FALSE(bad);
  EXPECT_THAT(bad.error(), HasSubstr("regex at offset"));
  o.regex = "(?<value>[0-9.]+)";
  bad = LineParser::Create(o);
  ASSERT_FALSE(bad);
  EXPECT_THAT(bad.error(), HasSubstr("no (?<field>...) group"));
}

TEST(LineFramer, SplitsTornAndOverlongLinesAndResynchronises) {
  LineFramer f(32);
  EXPECT_TRUE(f.Feed("115014.0  484").empty());
  EXPECT_THAT(f.Feed("84.12 99\r\n115015.0"),
              ::testing::ElementsAre("115014.0  48484.12 99"));
  EXPECT_THAT(f.Feed("  48484.13 99\n\n"),
              ::testing::ElementsAre("115015.0  48484.13 99"));
  EXPECT_TRUE(f.Feed(std::string(100, 'x')).empty());  // garbage without a line end
  EXPECT_THAT(f.Feed("zz\nA\n"), ::testing::ElementsAre("A"));
  EXPECT_EQ(f.overlong(), 1u);
  f.Feed("half a li");
  f.Reset();  // e.g. after reopening the port
  EXPECT_THAT(f.Feed("ne\nB\n"), ::testing::ElementsAre("B"));
}

TEST(SimTmi, FormatsLikeTheInstrument) {
  EXPECT_EQ(
      SimTmi::FormatLine(LineFormat::kGsm19, 11 * 3600 + 50 * 60 + 14.04, 48484.12, 99),
      "115014.0  48484.12 99\r\n");
  EXPECT_EQ(SimTmi::FormatLine(LineFormat::kG882, 0, 52345.1234, 547),
            "$52345.123,0547\r\n");
}

// Reads from a running simulated instrument until `want` readings arrived.
std::vector<TmiReading> ReadFor(TmiSource* src, size_t want, double max_s) {
  std::vector<TmiReading> got;
  const auto end =
      std::chrono::steady_clock::now() + std::chrono::duration<double>(max_s);
  while (got.size() < want && std::chrono::steady_clock::now() < end) {
    const Status s = src->Poll(100, &got);
    EXPECT_TRUE(s) << s.error();
    if (!s) break;
  }
  return got;
}

TEST(SerialTmi, ReadsTheSimulatedInstrumentThroughAPty) {
  SimTmiOptions so;
  so.rate_hz = 100;
  so.field = [](double t) { return 55000 + 10 * t; };  // a fast drift, to check ordering
  so.noise_nT = 0.01;
  so.garbage_fraction = 0.1;
  so.low_quality_fraction = 0.1;
  so.torn_fraction = 0.05;
  Result<std::unique_ptr<SimTmi>> sim = SimTmi::Create(so);
  ASSERT_TRUE(sim) << sim.error();
  SerialOptions o;
  o.device = (*sim)->slave_path();
  o.parser.min_quality = 50;
  Result<std::unique_ptr<TmiSource>> src = OpenSerialTmi(o);
  ASSERT_TRUE(src) << src.error();
  EXPECT_EQ((*src)->name(), "serial:" + o.device);
  (*sim)->Start();
  const std::vector<TmiReading> got = ReadFor(src->get(), 100, 10);
  (*sim)->Stop();
  ASSERT_GE(got.size(), 100u);
  for (size_t k = 1; k < got.size(); ++k) {
    EXPECT_GE(got[k].at.mono_ns, got[k - 1].at.mono_ns);
    EXPECT_GT(got[k].field_nT, got[k - 1].field_nT - 0.1);  // the drift, in order
  }
  for (const TmiReading& r : got) {
    EXPECT_NEAR(r.field_nT, 55000, 30);
    EXPECT_EQ(r.quality, 99);
    EXPECT_GT(r.at.utc_ns, 1'600'000'000LL * 1'000'000'000LL);
  }
  const TmiCounters& c = (*src)->counters();
  EXPECT_GT(c.garbage, 3u);      // garbage lines and torn ones are counted, not read
  EXPECT_GT(c.low_quality, 3u);  // and low-quality readings are dropped and counted
  EXPECT_EQ(c.readings, got.size());
}

TEST(SerialTmi, MissingNonSerialAndBusyDevicesAreNamed) {
  SerialOptions o;
  o.device = "/dev/nonexistent-tty";
  Result<std::unique_ptr<TmiSource>> r = OpenSerialTmi(o);
  ASSERT_FALSE(r);
  EXPECT_THAT(r.error(),
              HasSubstr("serial:/dev/nonexistent-tty: cannot open: No such file"));
  const std::string plain = ::testing::TempDir() + "/not-a-tty";
  std::ofstream(plain) << "x";
  o.device = plain;
  r = OpenSerialTmi(o);
  ASSERT_FALSE(r);
  EXPECT_THAT(r.error(), HasSubstr("not a serial port"));
  Result<std::unique_ptr<SimTmi>> sim = SimTmi::Create(SimTmiOptions());
  ASSERT_TRUE(sim);
  o.device = (*sim)->slave_path();
  Result<std::unique_ptr<TmiSource>> first = OpenSerialTmi(o);
  ASSERT_TRUE(first) << first.error();
  r = OpenSerialTmi(o);
  ASSERT_FALSE(r);
  EXPECT_THAT(r.error(), HasSubstr("busy"));
  o.baud = 12345;
  r = OpenSerialTmi(o);
  ASSERT_FALSE(r);
  EXPECT_THAT(r.error(), HasSubstr("baud 12345 is not a standard rate"));
}

}  // namespace
}  // namespace tensorcal::drivers::tmi

#include <cstring>

#include "drivers/tmi/modbus_tmi.h"
#include "tests/modbus_magnetometer.h"

namespace tensorcal::drivers::tmi {
namespace {

using testing::ModbusMagnetometer;

TEST(ModbusTmi, DecodesFloat32AndScaledInt32InEitherWordOrder) {
  ModbusTmiOptions o;
  float f = 55012.5f;
  uint32_t u;
  std::memcpy(&u, &f, 4);
  const std::array<uint16_t, 2> hi_lo = {static_cast<uint16_t>(u >> 16),
                                         static_cast<uint16_t>(u)};
  EXPECT_DOUBLE_EQ(*DecodeField(hi_lo, o), 55012.5);
  o.high_word_first = false;
  const std::array<uint16_t, 2> lo_hi = {hi_lo[1], hi_lo[0]};
  EXPECT_DOUBLE_EQ(*DecodeField(lo_hi, o), 55012.5);
  o = ModbusTmiOptions();
  o.float32 = false;
  o.nt_per_count = 0.01;
  const int32_t counts = 5501250;
  const std::array<uint16_t, 2> c = {
      static_cast<uint16_t>(static_cast<uint32_t>(counts) >> 16),
      static_cast<uint16_t>(counts & 0xffff)};
  EXPECT_NEAR(*DecodeField(c, o), 55012.5, 1e-9);
  o.float32 = true;
  const std::array<uint16_t, 2> nan = {0x7fc0, 0};
  EXPECT_FALSE(DecodeField(nan, o));
}

TEST(ModbusTmi, PollsTheInstrumentWithTheQualityFilter) {
  ModbusMagnetometer mag;
  mag.SetFloat(54321.25f, 95);
  ModbusTmiOptions o;
  o.endpoint = "tcp://127.0.0.1:" + std::to_string(mag.port());
  o.field_register = 10;
  o.quality_register = 12;
  o.min_quality = 50;
  o.rate_hz = 50;
  auto src = OpenModbusTmi(o);
  ASSERT_TRUE(src) << src.error();
  std::vector<TmiReading> got;
  const auto poll_for = [&](double s) {
    const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(s);
    while (std::chrono::steady_clock::now() < end) ASSERT_TRUE((*src)->Poll(20, &got));
  };
  poll_for(0.3);
  ASSERT_GE(got.size(), 5u);
  EXPECT_LE(got.size(), 20u);  // polled at the instrument's rate, not as fast as possible
  EXPECT_DOUBLE_EQ(got.back().field_nT, 54321.25);
  EXPECT_EQ(got.back().quality, 95);
  EXPECT_GT(got.back().at.utc_ns, 0);
  const size_t before = got.size();
  mag.SetFloat(54321.25f, 10);  // low quality: dropped and counted
  poll_for(0.2);
  EXPECT_EQ(got.size(), before);
  EXPECT_GT((*src)->counters().low_quality, 3u);
  mag.Set(0x7fc00000, 99);  // NaN: garbage
  poll_for(0.2);
  EXPECT_EQ(got.size(), before);
  EXPECT_GT((*src)->counters().garbage, 3u);
}

TEST(ModbusTmi, AMissingInstrumentIsNamed) {
  ModbusTmiOptions o;
  o.endpoint = "tcp://127.0.0.1:1";
  const auto src = OpenModbusTmi(o);
  ASSERT_FALSE(src);
  EXPECT_THAT(
      src.error(),
      HasSubstr("tmi modbus tcp://127.0.0.1:1: cannot connect: Connection refused"));
  o.quality_register = 1;
  EXPECT_THAT(OpenModbusTmi(o).error(), HasSubstr("overlaps the field's two registers"));
}

}  // namespace
}  // namespace tensorcal::drivers::tmi

#include <array>

#include "drivers/adc/sim_adc.h"
#include "drivers/registry.h"
#include "drivers/template/template_driver.h"

namespace tensorcal::drivers {
namespace {

TEST(Registry, NamesEveryBackendAndSaysWhatIsMissing) {
  EXPECT_TRUE(CheckBackend(Kind::kAdc, "usb"));  // this build has libusb
  EXPECT_TRUE(CheckBackend(Kind::kAdc, "sim"));
  EXPECT_TRUE(CheckBackend(Kind::kPlatform, "modbus"));
  EXPECT_TRUE(CheckBackend(Kind::kTmi, "replay"));
  const Status s = CheckBackend(Kind::kAdc, "firewire");
  ASSERT_FALSE(s);
  EXPECT_EQ(s.error(), "unknown driver 'firewire' for the adc (known: usb, sim, replay)");
  int built = 0;
  for (const BackendInfo& b : AllBackends()) {
    EXPECT_FALSE(b.what.empty()) << b.name;
    built += b.built;
    if (!b.built) {
      EXPECT_FALSE(b.needs.empty()) << b.name;
    }
  }
  EXPECT_EQ(built, 15);  // with libgps: gpsd, sim, replay, none for the gnss
  EXPECT_EQ(BackendNames(Kind::kTmi), "serial, modbus, sim, replay");
  EXPECT_EQ(BackendNames(Kind::kPlatform), "modbus, sim, manual, replay");
  EXPECT_EQ(BackendNames(Kind::kGnss), "gpsd, sim, replay, none");
}

// A row whose library was missing at build time has no open function; asking
// for it says so in the words CheckBackend uses, and nothing is opened.
TEST(Registry, ACompiledOutRowSaysWhatItNeeds) {
  const std::array<Backend<Kind::kAdc>, 2> rows = {{
      {"usb", "the card", "libusb-1.0", nullptr},
      {"sim", "a simulated card", "",
       [](const AdcSettings& s) -> Result<std::unique_ptr<adc::AdcDevice>> {
         adc::SimAdcOptions o;
         o.adc = s.adc;
         return adc::MakeSimAdc(o);
       }},
  }};
  Result<const Backend<Kind::kAdc>*> usb =
      FindBackend<Kind::kAdc>(std::span<const Backend<Kind::kAdc>>(rows), "usb");
  ASSERT_FALSE(usb);
  EXPECT_EQ(usb.error(), "driver usb for the adc is not compiled in (needs libusb-1.0)");
  EXPECT_EQ(usb.error(), NotCompiledIn(Kind::kAdc, "usb", "libusb-1.0"));
  Result<const Backend<Kind::kAdc>*> sim =
      FindBackend<Kind::kAdc>(std::span<const Backend<Kind::kAdc>>(rows), "sim");
  ASSERT_TRUE(sim) << sim.error();
  Result<std::unique_ptr<adc::AdcDevice>> dev = (*sim)->open(AdcSettings());
  ASSERT_TRUE(dev) << dev.error();
  EXPECT_EQ((*dev)->name(), "adc sim");
}

// Every kind opens through its table, and the replay rows say what they lack.
TEST(Registry, OpensEveryKindByName) {
  auto a = Open<Kind::kAdc>("sim", AdcSettings());
  ASSERT_TRUE(a) << a.error();
  EXPECT_EQ((*a)->name(), "adc sim");
  auto t = Open<Kind::kTmi>("replay", TmiSettings());
  ASSERT_FALSE(t);
  EXPECT_EQ(t.error(),
            "driver replay for the tmi needs the capture file to play (adc.capture)");
  auto p = Open<Kind::kPlatform>("carrier-pigeon", PlatformSettings());
  ASSERT_FALSE(p);
  EXPECT_EQ(p.error(), CheckBackend(Kind::kPlatform, "carrier-pigeon").error());
  EXPECT_EQ(
      p.error(),
      "unknown driver 'carrier-pigeon' for the platform (known: modbus, sim, manual, "
      "replay)");
}

TEST(Registry, TheTemplateDriverCompilesAndValidates) {
  thermometer::Options o;
  std::string why;
  EXPECT_TRUE(o.IsValid(&why));
  o.rate_hz = 0;
  EXPECT_FALSE(o.IsValid(&why));
  EXPECT_EQ(why, "rate_hz must be > 0");
}

}  // namespace
}  // namespace tensorcal::drivers
