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
