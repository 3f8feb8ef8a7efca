// The GNSS kind (docs/drivers.md#gnss-receiver): the position track's interpolation, the
// simulated survey, the TPV capture record, and the gpsd backend against a real gpsd fed
// by gpsfake with the NMEA log in tests/data/gnss.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>

#include "capture/capture.h"
#include "drivers/registry.h"
#include "rig/lines.h"
#include "rig/position_track.h"
#include "tests/gpsfake.h"
#include "tests/temp_dir.h"

namespace tensorcal {
namespace {

using drivers::gnss::kNaN;
using drivers::gnss::Tpv;
namespace gnss = drivers::gnss;
constexpr int64_t kS = 1'000'000'000;
const std::string kData = TENSORCAL_TEST_DATA;

Tpv Fix(int64_t utc_ns, double lat, double lon, double alt = 10, int mode = 3) {
  Tpv t;
  t.utc_ns = utc_ns;
  t.mode = mode;
  t.lat_deg = lat;
  t.lon_deg = lon;
  t.alt_m = alt;
  t.eph_m = 0.5;
  return t;
}

TEST(PositionTrack, BetweenTwoFixesThePositionIsLinearInTime) {
  rig::PositionTrack track;
  ASSERT_TRUE(track.Add(Fix(100 * kS, 52.0, 5.0, 10)));
  ASSERT_TRUE(track.Add(Fix(101 * kS, 52.001, 5.002, 12)));
  const rig::FramePosition p = track.At(100 * kS + kS / 4);
  EXPECT_EQ(p.fix, 3);
  EXPECT_NEAR(p.lat_deg, 52.00025, 1e-12);
  EXPECT_NEAR(p.lon_deg, 5.0005, 1e-12);
  EXPECT_NEAR(p.alt_m, 10.5, 1e-12);
  EXPECT_NEAR(p.age_s, 0.25, 1e-12);  // from the fix before it
  EXPECT_FALSE(p.stale);
  // On a fix exactly: that fix.
  EXPECT_EQ(track.At(101 * kS).lat_deg, 52.001);
}

// The attitude on every frame: the course over ground, interpolated the short
// way round (350° → 10° passes north, not south), plus the mounting offset;
// none without a course or below the minimum speed, where the course is noise.
TEST(PositionTrack, TheHeadingIsTheCourseTheShortWayPlusTheOffset) {
  rig::PositionTrack track({.heading_offset_deg = -5});
  Tpv a = Fix(100 * kS, 52.0, 5.0), b = Fix(101 * kS, 52.00001, 5.0);
  a.track_deg = 350;
  b.track_deg = 10;
  a.speed_m_s = b.speed_m_s = 2;
  ASSERT_TRUE(track.Add(a) && track.Add(b));
  EXPECT_NEAR(track.At(100 * kS + kS / 4).heading_deg, 355 - 5, 1e-9);
  EXPECT_NEAR(track.At(100 * kS + 3 * kS / 4).heading_deg, 0, 1e-9);  // 5° − 5°
  EXPECT_NEAR(track.At(102 * kS).heading_deg, 5, 1e-9);  // held after the newest
  EXPECT_EQ(track.At(100 * kS).roll_deg, 0);             // a level rig
  Tpv slow = Fix(103 * kS, 52.00002, 5.0);
  slow.track_deg = 90;
  slow.speed_m_s = 0.1;
  ASSERT_TRUE(track.Add(slow));
  EXPECT_TRUE(std::isnan(track.At(103 * kS).heading_deg));
  Tpv none = Fix(104 * kS, 52.00002, 5.0);  // no course at all
  ASSERT_TRUE(track.Add(none));
  EXPECT_TRUE(std::isnan(track.At(104 * kS).heading_deg));
  EXPECT_TRUE(std::isnan(track.At(50 * kS).heading_deg));  // before the first fix
}

// A line across the antimeridian: the position goes the short way (0.2°, not
// 359.8° back across Greenwich) and stays in [-180, 180).
TEST(PositionTrack, AcrossTheAntimeridianTheLongitudeGoesTheShortWay) {
  rig::PositionTrack track;
  ASSERT_TRUE(track.Add(Fix(100 * kS, -17.0, 179.9)));
  ASSERT_TRUE(track.Add(Fix(101 * kS, -17.0, -179.9)));
  ASSERT_TRUE(track.Add(Fix(102 * kS, -17.0, 179.95)));  // and back west
  EXPECT_NEAR(track.At(100 * kS + kS / 4).lon_deg, 179.95, 1e-9);
  EXPECT_NEAR(track.At(100 * kS + kS / 2).lon_deg, -180.0, 1e-9);
  EXPECT_NEAR(track.At(100 * kS + 3 * kS / 4).lon_deg, -179.95, 1e-9);
  EXPECT_NEAR(track.At(101 * kS + kS / 2).lon_deg, -179.975, 1e-9);
  for (int q = 0; q <= 8; ++q) {
    const double lon = track.At(100 * kS + q * kS / 4).lon_deg;
    EXPECT_GE(lon, -180.0);
    EXPECT_LT(lon, 180.0);
  }
}

TEST(PositionTrack, AfterTheNewestFixItIsHeldAndAgesIntoStale) {
  rig::PositionTrack track({.stale_s = 2});
  track.Add(Fix(100 * kS, 52.0, 5.0));
  rig::FramePosition p = track.At(101 * kS + kS / 2);
  EXPECT_EQ(p.fix, 3);
  EXPECT_EQ(p.lat_deg, 52.0);
  EXPECT_NEAR(p.age_s, 1.5, 1e-12);
  EXPECT_FALSE(p.stale);
  p = track.At(102 * kS + 1);
  EXPECT_TRUE(p.stale);
  EXPECT_EQ(p.lat_deg, 52.0);  // still where it last was, marked
}

TEST(PositionTrack, AReportWithoutFixGivesFixZeroAgedFromTheLastFix) {
  rig::PositionTrack track({.stale_s = 2});
  EXPECT_EQ(track.At(100 * kS).fix, 0);
  EXPECT_TRUE(std::isnan(track.At(100 * kS).age_s));  // never a fix: no age
  EXPECT_FALSE(track.At(100 * kS).stale);
  track.Add(Fix(100 * kS, 52.0, 5.0));
  track.Add(Fix(101 * kS, kNaN, kNaN, kNaN, 1));  // the receiver lost the sky
  const rig::FramePosition p = track.At(103 * kS + kS / 2);
  EXPECT_EQ(p.fix, 0);
  EXPECT_TRUE(std::isnan(p.lat_deg));
  EXPECT_NEAR(p.age_s, 3.5, 1e-12);
  EXPECT_TRUE(p.stale);
  // A frame between the fix and the no-fix report keeps the fix (not mixed).
  const rig::FramePosition q = track.At(100 * kS + kS / 2);
  EXPECT_EQ(q.fix, 3);
  EXPECT_EQ(q.lat_deg, 52.0);
  // A frame before the first report: no fix.
  EXPECT_EQ(track.At(99 * kS).fix, 0);
}

TEST(PositionTrack, AFixWithoutHeightGivesNaNAltitudeNotZero) {
  rig::PositionTrack track;
  track.Add(Fix(100 * kS, 52.0, 5.0, kNaN, 3));  // a first 3-D fix, no height yet
  track.Add(Fix(101 * kS, 52.0, 5.0, 10, 3));
  EXPECT_TRUE(std::isnan(track.At(100 * kS + kS / 2).alt_m));
  EXPECT_TRUE(std::isnan(track.At(100 * kS).alt_m));
  EXPECT_EQ(track.At(101 * kS).alt_m, 10);
  // A 2-D fix has no height either, and mixed with a 3-D one is 2-D.
  track.Add(Fix(102 * kS, 52.0, 5.0, 11, 2));
  const rig::FramePosition p = track.At(101 * kS + kS / 2);
  EXPECT_EQ(p.fix, 2);
  EXPECT_TRUE(std::isnan(p.alt_m));
  // And the TENSOR line says null, not 0.
  rig::TensorFrame f;
  f.position = p;
  const std::string line = rig::TensorLine(f, 0);
  EXPECT_THAT(line, ::testing::HasSubstr(R"("alt":null,"fix":2)"));
}

TEST(PositionTrack, ReportsOutOfOrderOrWithoutTimeAreDroppedAndTheRingIsBounded) {
  rig::PositionTrack track({.stale_s = 2, .capacity = 4});
  EXPECT_FALSE(track.Add(Fix(0, 52, 5)));  // gpsd's first TPV may have no time
  for (int k = 0; k < 10; ++k) EXPECT_TRUE(track.Add(Fix((100 + k) * kS, 52 + k, 5)));
  EXPECT_FALSE(track.Add(Fix(105 * kS, 0, 0)));  // not after the newest
  EXPECT_EQ(track.size(), 4u);
  EXPECT_NEAR(track.At(108 * kS + kS / 2).lat_deg, 60.5, 1e-9);
  EXPECT_EQ(track.At(100 * kS).fix, 0);  // fell out of the ring: before the first
}

TEST(SimGnss, TheSurveyIsParallelLinesAtTheSetSpeedAndSpacing) {
  gnss::SimGnssOptions o;
  o.heading_deg = 90;  // east
  o.speed_m_s = 2;
  o.line_length_m = 100;
  o.line_spacing_m = 10;
  const double m_per_deg_lat = 6371008.8 * M_PI / 180;
  const double m_per_deg_lon = m_per_deg_lat * std::cos(o.origin_lat_deg * M_PI / 180);
  auto east = [&](const gnss::SurveyPoint& p) {
    return (p.lon_deg - o.origin_lon_deg) * m_per_deg_lon;
  };
  auto south = [&](const gnss::SurveyPoint& p) {
    return (o.origin_lat_deg - p.lat_deg) * m_per_deg_lat;
  };
  EXPECT_NEAR(east(gnss::SurveyAt(o, 25)), 50, 1e-6);  // 2 m/s for 25 s
  EXPECT_NEAR(south(gnss::SurveyAt(o, 25)), 0, 1e-6);
  EXPECT_NEAR(gnss::SurveyAt(o, 25).track_deg, 90, 1e-9);
  // After the line and the 10 m step (55 s), the next line runs back west,
  // 10 m to the right (south) of the first.
  const gnss::SurveyPoint back = gnss::SurveyAt(o, 55 + 10);
  EXPECT_NEAR(east(back), 80, 1e-6);
  EXPECT_NEAR(south(back), 10, 1e-6);
  EXPECT_NEAR(back.track_deg, 270, 1e-9);
}

TEST(SimGnss, TheBackendReportsFreshThreeDFixesThroughTheRegistry) {
  drivers::GnssSettings s;
  s.sim.rate_hz = 20;
  auto g = drivers::Open<drivers::Kind::kGnss>("sim", s);
  ASSERT_TRUE(g) << g.error();
  EXPECT_EQ((*g)->name(), "gnss sim");
  std::vector<Tpv> got;
  for (int k = 0; k < 200 && got.size() < 5; ++k) ASSERT_TRUE((*g)->Poll(100, &got));
  ASSERT_GE(got.size(), 5u);
  for (size_t k = 1; k < got.size(); ++k) {
    EXPECT_EQ(got[k].utc_ns - got[k - 1].utc_ns, kS / 20);  // on its report grid
    EXPECT_EQ(got[k].mode, 3);
    EXPECT_NEAR(got[k].alt_m, 10, 1e-12);
    EXPECT_GT(got[k].lat_deg, got[k - 1].lat_deg);  // the first line runs north
  }
  const int64_t late = got.back().at.utc_ns - got.back().utc_ns;
  EXPECT_GE(late, 0);
  s.sim.speed_m_s = 0;
  auto bad = drivers::Open<drivers::Kind::kGnss>("sim", s);
  ASSERT_FALSE(bad);
  EXPECT_THAT(bad.error(), ::testing::HasSubstr("gnss sim: speed_m_s"));
}

TEST(GnssRegistry, ACompiledOutGpsdSaysWhatItNeedsAndNoneNeverReports) {
  EXPECT_EQ(drivers::NotCompiledIn(drivers::Kind::kGnss, "gpsd", "libgps"),
            "driver gpsd for the gnss is not compiled in (needs libgps)");
  const std::array<drivers::Backend<drivers::Kind::kGnss>, 1> rows = {
      {{"gpsd", "a receiver through gpsd", "libgps", nullptr}}};
  auto row = drivers::FindBackend<drivers::Kind::kGnss>(
      std::span<const drivers::Backend<drivers::Kind::kGnss>>(rows), "gpsd");
  ASSERT_FALSE(row);
  EXPECT_EQ(row.error(), "driver gpsd for the gnss is not compiled in (needs libgps)");
  auto none = drivers::Open<drivers::Kind::kGnss>("none", drivers::GnssSettings());
  ASSERT_TRUE(none);
  EXPECT_FALSE((*none)->reports());
  auto replay = drivers::Open<drivers::Kind::kGnss>("replay", drivers::GnssSettings());
  ASSERT_FALSE(replay);
  EXPECT_THAT(replay.error(), ::testing::HasSubstr("needs the capture file"));
  auto bad = drivers::Open<drivers::Kind::kGnss>("gpsd", [] {
    drivers::GnssSettings s;
    s.gpsd.server = "localhost";
    return s;
  }());
  ASSERT_FALSE(bad);
  EXPECT_THAT(bad.error(), ::testing::HasSubstr("expected HOST:PORT"));
}

TEST(GnssCapture, ATpvRecordRoundTripsEveryFieldAndNaN) {
  capture::Record r;
  r.type = capture::RecordType::kGnssTpv;
  r.at = {123, 456};
  r.gnss = Fix(789, 52.123456789, -5.5, kNaN, 3);
  r.gnss.epv_m = 1.25;
  r.gnss.speed_m_s = 2.5;
  r.gnss.track_deg = 45;
  r.gnss.satellites = 9;
  const std::string bytes = capture::EncodeRecord(r);
  size_t used = 0;
  std::string why;
  std::optional<capture::Record> back = capture::DecodeRecord(bytes, &used, &why);
  ASSERT_TRUE(back) << why;
  EXPECT_EQ(used, bytes.size());
  EXPECT_EQ(back->type, capture::RecordType::kGnssTpv);
  EXPECT_EQ(back->gnss.utc_ns, 789);
  EXPECT_EQ(back->gnss.mode, 3);
  EXPECT_EQ(back->gnss.lat_deg, 52.123456789);
  EXPECT_EQ(back->gnss.lon_deg, -5.5);
  EXPECT_TRUE(std::isnan(back->gnss.alt_m));
  EXPECT_EQ(back->gnss.eph_m, 0.5);
  EXPECT_EQ(back->gnss.epv_m, 1.25);
  EXPECT_EQ(back->gnss.speed_m_s, 2.5);
  EXPECT_EQ(back->gnss.track_deg, 45);
  EXPECT_EQ(back->gnss.satellites, 9);
  EXPECT_EQ(back->gnss.at.mono_ns, 123);
  EXPECT_EQ(back->gnss.at.utc_ns, 456);
}

// The gpsd backend reads what a real gpsd makes of the committed NMEA log:
// every fix is one of the log's positions, 3-D at 10 m above mean sea level;
// the no-fix stretch comes as mode 1; gpsd going away is an error and a state.
TEST(Gpsd, TheBackendReadsTheLogsPositionsFromARealGpsd) {
  if (!testing::GpsFake::Available()) GTEST_SKIP() << testing::GpsFake::kMissing;
  testing::TempDir dir("gnss");
  const std::filesystem::path log = kData + "/gnss/line.nmea";
  const std::vector<testing::NmeaFix> fixes = testing::GgaFixes(log);
  ASSERT_EQ(fixes.size(), 110u);
  testing::GpsFake fake(testing::RetimeNmea(log, drivers::Timestamp::Now().utc_ns,
                                            dir.path() / "now.nmea"));
  ASSERT_TRUE(fake.WaitListening(60)) << "gpsfake did not start gpsd";
  drivers::GnssSettings s;
  s.gpsd.server = fake.server();
  auto g = drivers::Open<drivers::Kind::kGnss>("gpsd", s);
  ASSERT_TRUE(g) << g.error();
  std::vector<Tpv> got;
  int three_d = 0, no_fix = 0, timed = 0;
  for (auto end = std::chrono::steady_clock::now() + std::chrono::seconds(90);
       std::chrono::steady_clock::now() < end && (three_d < 10 || no_fix < 2);) {
    got.clear();
    ASSERT_TRUE((*g)->Poll(200, &got)) << "gpsd went away";
    for (const Tpv& t : got) {
      if (t.mode < 2) {
        no_fix += three_d > 0;  // the stretch after the first fixes
        EXPECT_TRUE(std::isnan(t.lat_deg));
        continue;
      }
      EXPECT_EQ(t.mode, 3);
      ++three_d;
      double best = 1;
      for (const testing::NmeaFix& f : fixes)
        best = std::min(best, std::hypot(f.lat - t.lat_deg, f.lon - t.lon_deg));
      EXPECT_LT(best, 1e-7) << t.lat_deg << " " << t.lon_deg << " is not in the log";
      if (std::isfinite(t.alt_m)) {
        EXPECT_NEAR(t.alt_m, 10.0, 1e-6);  // altMSL
      }
      timed += t.utc_ns > 0;  // gpsd's very first TPV may come before a time
    }
  }
  EXPECT_GE(three_d, 10);
  EXPECT_GE(timed, three_d - 1);
  EXPECT_GE(no_fix, 2);
  EXPECT_EQ((*g)->name(), "gnss gpsd " + fake.server());
  fake.Stop();
  Status lost = Status::Ok();
  for (int k = 0; k < 100 && lost; ++k) lost = (*g)->Poll(100, &got);
  ASSERT_FALSE(lost);
  EXPECT_THAT(lost.error(), ::testing::HasSubstr("gnss gpsd " + fake.server()));
  EXPECT_EQ((*g)->state(), gnss::GnssState::kDisconnected);
}

}  // namespace
}  // namespace tensorcal
