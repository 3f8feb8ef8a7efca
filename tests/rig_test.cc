// rig/: the stream's line formatters against the bytes the daemon sent before
// they existed (nlohmann dumps, snprintf, the server's STATUS round trip), and
// the processing path's temperature flag.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <ctime>
#include <nlohmann/json.hpp>
#include <random>

#include "formats/stream_json.h"
#include "rig/json_writer.h"
#include "rig/lines.h"
#include "rig/processor.h"

namespace tensorcal::rig {
namespace {

std::string Nl(double v) { return nlohmann::json(v).dump(); }
std::string Ours(double v) {
  std::string s;
  AppendJsonNumber(&s, v);
  return s;
}

TEST(JsonWriter, NumbersAreWrittenAsNlohmannWritesThem) {
  for (double v : {0.0, -0.0, 1.0, -5.0, 0.1, 1e-4, 1.5e-5, 1e-5, 123456789012345.0, 1e15,
                   1e16, 1.25e17, 1e300, 5e-324, 48484.12, 55000.0, 0.30000000000000004})
    EXPECT_EQ(Ours(v), Nl(v)) << v;
  std::mt19937_64 g(7);
  std::uniform_real_distribution<double> mant(-10, 10);
  std::uniform_int_distribution<int> ex(-30, 30);
  for (int k = 0; k < 20000; ++k) {
    const double v = mant(g) * std::pow(10.0, ex(g));
    ASSERT_EQ(Ours(v), Nl(v)) << v;
  }
  EXPECT_EQ(Ours(std::nan("")), "null");
}

TEST(JsonWriter, StringsAreEscapedAsNlohmannEscapesThem) {
  const std::string nasty = std::string("a\"b\\c\n\t\r\b\f") + '\x01' + '\x1f' + "é/";
  std::string s;
  AppendJsonString(&s, nasty);
  EXPECT_EQ(s, nlohmann::json(nasty).dump());
}

TEST(JsonWriter, StringsWithoutEscapesAreWrittenAsTheyAre) {
  for (std::string v : {"", "TENSOR", "2026-12-13T04:05:06Z", "é/ü"}) {
    std::string s;
    AppendJsonString(&s, v);
    EXPECT_EQ(s, nlohmann::json(v).dump());
  }
}

std::string PrintfFixed(double v, int d) {
  char b[512];
  std::snprintf(b, sizeof b, "%.*f", d, v);
  return std::string(b);
}

std::string OurFixed(double v, int d) {
  std::string s;
  AppendFixed(&s, v, d);
  return s;
}

// Fixed() is std::to_chars now: the same bytes as the snprintf("%.*f") the stream
// was built with, for the magnitudes and decimals it uses and the edges.
TEST(JsonWriter, FixedIsPrintfsFixedFormat) {
  for (double v : {0.0, -0.0, -0.00001, 0.00005, 0.00015, 2.5, -2.5, 1e-300, 1e300,
                   -1.7976931348623157e308, 48484.12345, 55000.0, 179.99999999})
    for (int d : {0, 3, 4, 6, 8, 9}) EXPECT_EQ(OurFixed(v, d), PrintfFixed(v, d)) << v;
  std::mt19937_64 g(11);
  std::uniform_real_distribution<double> mant(-10, 10);
  std::uniform_int_distribution<int> ex(-8, 6), dec(0, 9);
  for (int k = 0; k < 50000; ++k) {
    const double v = mant(g) * std::pow(10.0, ex(g));
    const int d = dec(g);
    ASSERT_EQ(OurFixed(v, d), PrintfFixed(v, d)) << v << " " << d;
  }
}

// AppendFixed rounds |v|·10^d itself when the product settles the digits, and
// hands the rest to to_chars: the same bytes as printf at the halves where a
// product's rounding error could tip it (v = (k + ½)/10^d and its neighbours,
// exact ties among them), and over a TENSOR line's magnitudes and decimals.
TEST(JsonWriter, FixedIsPrintfsAtAndNextToTheHalves) {
  std::mt19937_64 g(23);
  std::uniform_int_distribution<int64_t> whole(0, 99'999'999'999);
  for (int k = 0; k < 40000; ++k) {
    const int d = k % 10;
    const double half = (static_cast<double>(whole(g) >> (3 * d)) + 0.5) /
                        std::pow(10.0, d) * (k % 3 == 0 ? -1 : 1);
    for (double v : {half, std::nextafter(half, 0.0), std::nextafter(half, 1e300),
                     std::nextafter(half, -1e300)})
      ASSERT_EQ(OurFixed(v, d), PrintfFixed(v, d)) << v << " " << d;
  }
  std::uniform_real_distribution<double> value(-70000, 70000);
  for (int k = 0; k < 200000; ++k) {
    const double v = value(g) / (k % 2 ? 1 : 1000);
    const int d = (k % 4 == 0) ? 8 : 3 + k % 4;
    ASSERT_EQ(OurFixed(v, d), PrintfFixed(v, d)) << v << " " << d;
  }
}

// IsoTime writes its digits itself now: the bytes of gmtime_r + snprintf.
TEST(JsonWriter, IsoTimeIsTheStreamsTimeFormat) {
  auto reference = [](int64_t ns) {
    const std::time_t secs = static_cast<std::time_t>(ns / 1'000'000'000);
    const int ms = static_cast<int>((ns % 1'000'000'000) / 1'000'000);
    std::tm tm{};
    gmtime_r(&secs, &tm);
    char b[96];
    std::snprintf(b, sizeof b, "%04d-%02d-%02dT%02d:%02d:%02d.%03dZ", tm.tm_year + 1900,
                  tm.tm_mon + 1, tm.tm_mday, tm.tm_hour, tm.tm_min, tm.tm_sec, ms);
    return std::string(b);
  };
  EXPECT_EQ(formats::IsoTime(0), "1970-01-01T00:00:00.000Z");
  EXPECT_EQ(formats::IsoTime(951'782'400'999'999'999), "2000-02-29T00:00:00.999Z");
  EXPECT_EQ(formats::IsoTime(INT64_MAX), reference(INT64_MAX));            // 2262
  EXPECT_EQ(formats::IsoTime(-1'500'000'000), reference(-1'500'000'000));  // before 1970
  std::mt19937_64 g(5);
  std::uniform_int_distribution<int64_t> t(-2'000'000'000'000'000'000,
                                           9'000'000'000'000'000'000);
  for (int k = 0; k < 20000; ++k) {
    const int64_t ns = t(g);
    ASSERT_EQ(formats::IsoTime(ns), reference(ns)) << ns;
  }
}

TEST(Lines, CalibrationAndSessionKeepTheBytesOfTheirNlohmannDumps) {
  nlohmann::ordered_json j;
  j["class"] = "CALIBRATION";
  j["id"] = "2026-12-13T04:05:06Z";
  j["method"] = "artificial";
  j["verdict"] = "fail";
  const std::array<double, 4> rmse = {0.123456789, 2.0, 1e-5, 3.25};
  j["tmi_rmse_nT"] = rmse;
  EXPECT_EQ(CalibrationLine("2026-12-13T04:05:06Z", "artificial", false, rmse), j.dump());
  nlohmann::ordered_json s;
  s["class"] = "SESSION";
  s["name"] = "s1";
  s["state"] = "running";
  s["posture"] = 3;
  s["of"] = 136;
  EXPECT_EQ(SessionLine("s1", "running", 3, 136), s.dump());
  // A failed session says why, as daemon/session.cc's nlohmann line did.
  s["state"] = "failed";
  s["reason"] = "sessions/s1/postures.csv: No space left on device \"×\"";
  EXPECT_EQ(SessionLine("s1", "failed", 3, 136,
                        "sessions/s1/postures.csv: No space left on device \"×\""),
            s.dump());
  EXPECT_EQ(TooManyClientsLine(64),
            R"x({"class":"ERROR","message":"too many clients (64)"})x");
}

TEST(Lines, FixedLinesKeepTheirBytes) {
  EXPECT_EQ(VersionLine("tensorcal 0.1.0"),
            R"({"class":"VERSION","release":"tensorcal 0.1.0","proto":1})");
  EXPECT_EQ(DroppedLine(42), R"({"class":"DROPPED","lines":42})");
  EXPECT_EQ(
      ErrorLine(R"(unknown command; send {"cmd":"status"})"),
      R"({"class":"ERROR","message":"unknown command; send {\"cmd\":\"status\"}"})");
  // The daemon's TMI line before rig/ existed, with "t" added at the end.
  EXPECT_EQ(
      TmiLine({.utc_ns = 1'765'584'000'250'000'000, .field_nT = 48484.12, .quality = 99}),
      R"({"class":"TMI","time":"2025-12-13T00:00:00.250Z","field":48484.120,"quality":99})");
  EXPECT_EQ(
      TmiLine({.utc_ns = 0, .t = 1.5, .reading = false, .dropped = "no field"}),
      R"({"class":"TMI","time":"1970-01-01T00:00:00.000Z","dropped":"no field","t":1.500000})");
}

TEST(Lines, TheStatusLineIsWhatTheServerSentForTheSameMembers) {
  StatusReport r;
  r.session = "running 3/136";
  r.calibration = "cal-1";
  r.devices = {
      {.key = "tmi", .name = "tmi serial", .state = "ok"},
      {.key = "adc", .name = "adc sim", .state = "unplugged", .last_error = "x"}};
  r.outputs = {{.key = "stream", .state = "ok", .dropped = 7}};
  r.counters = {{"frames", 1000}, {"gaps", 1}, {"tensors", 100}};
  // What daemon/stream_server.cc does with the daemon's members: a round trip
  // through nlohmann::json (sorted keys), then the client's own counters.
  nlohmann::ordered_json st;
  st["class"] = "STATUS";
  const nlohmann::json members = nlohmann::json::parse(StatusMembers(r));
  for (auto& [k, v] : members.items()) st[k] = v;
  st["client"] = {{"sent", 5}, {"dropped", 2}, {"queued", 1}};
  st["clients"] = 2;
  EXPECT_EQ(StatusLine(r, {.sent = 5, .dropped = 2, .queued = 1, .clients = 2}),
            st.dump());
}

TEST(Lines, ATensorLineHasEveryMemberOfSpec93AndTheGapWhenThereIsOne) {
  TensorFrame f;
  f.seq = 12;
  f.mono_ns = 2'500'000'000;
  f.utc_ns = 1'765'584'000'000'000'000;
  for (auto& v : f.b) v.setZero();
  f.tensor.centre = calib::Vec3(1, 2, 3);
  f.tensor.tmi = 4;
  f.tensor.g.setZero();
  f.calibration = rig::CalibrationId::Of("c");
  f.gap_before = true;
  f.gap_reason = "3 blocks dropped";
  const nlohmann::json j = nlohmann::json::parse(TensorLine(f, 500'000'000));
  EXPECT_EQ(j["class"], "TENSOR");
  EXPECT_EQ(j["time"], formats::IsoTime(f.utc_ns));
  EXPECT_DOUBLE_EQ(j["t"].get<double>(), 2.0);
  EXPECT_EQ(j["seq"], 12);
  EXPECT_EQ(j["b"], nlohmann::json::parse("[1,2,3]"));
  for (const char* k :
       {"tmi", "G", "Bxx", "Bxy", "Bxz", "Byx", "Byy", "Byz", "calibration"})
    EXPECT_TRUE(j.contains(k)) << k;
  EXPECT_EQ(j["gap"], true);
  EXPECT_EQ(j["gap_reason"], "3 blocks dropped");
  for (const char* k : {"temp_C", "temp_out_of_range", "lat", "fix", "gnss_age_s"})
    EXPECT_FALSE(j.contains(k)) << k << ": no temperature source, no GNSS";
}

// Temperature and position are appended after every member of the TENSOR line
// (docs/stream.md#tensor).
TEST(Lines, ATensorLineEndsWithTemperatureAndPositionWhenTheFrameHasThem) {
  TensorFrame f;
  for (auto& v : f.b) v.setZero();
  f.tensor.g.setZero();
  f.temp_C = 23.4567;
  f.temp_out_of_range = true;
  f.position = FramePosition{.lat_deg = 52.123456789,
                             .lon_deg = -1.5,
                             .alt_m = 80.25,
                             .fix = 3,
                             .age_s = 0.25,
                             .stale = true};
  std::string line = TensorLine(f, 0);
  EXPECT_NE(line.find(R"("calibration":"","temp_C":23.457,"temp_out_of_range":true,)"
                      R"("lat":52.12345679,"lon":-1.50000000,"alt":80.250,"fix":3,)"
                      R"("gnss_age_s":0.250,"gnss_stale":true})"),
            std::string::npos)
      << line;
  f.position->fix = 0;
  f.position->stale = false;
  const nlohmann::json j = nlohmann::json::parse(TensorLine(f, 0));
  EXPECT_TRUE(j["lat"].is_null() && j["lon"].is_null() && j["alt"].is_null()) << j;
  EXPECT_EQ(j["fix"], 0);
  EXPECT_FALSE(j.contains("gnss_stale"));
  f.temp_error_nT = 0.61234;
  EXPECT_NE(TensorLine(f, 0).find(R"("temp_C":23.457,"temp_predicted_error_nT":0.612,)"),
            std::string::npos);
}

// A frame of 16 channels: the sensors see a 50 000 nT field along every sensor's
// x axis, channels 12..15 carry every head at temp_C (100 °C/V on ±10 V).
drivers::adc::AdcBlock FrameAt(double temp_C) {
  drivers::adc::AdcBlock b;
  b.channels = 16;
  b.codes.assign(16, 32768);
  for (int n = 0; n < calib::kSensors; ++n)
    b.codes[3 * n] = static_cast<uint16_t>(32768 + 50000 / (10 / 32768.0 * 10000));
  for (int c = 12; c < 16; ++c)
    b.codes[c] =
        static_cast<uint16_t>(std::lround(32768 + temp_C / (100 * 10 / 32768.0)));
  return b;
}

// The temperature flag: a head beyond the calibrated range is out of range where the
// temperature model's predicted error (calib::TemperatureErrorModel) exceeds the
// limit, however far beyond; a model without σ falls back to the margin.
TEST(Processor, BeyondTheRangeTheFlagFollowsThePredictedErrorOrWithoutOneTheMargin) {
  RigConfig rig;
  rig.temperature.channel = {12, 13, 14, 15};
  rig.temperature.smooth_s = 0;  // every frame its own temperature
  rig.temperature.max_predicted_error_nT = 0.5;
  rig.temperature.margin_C = 5;
  calib::Calibration cal;  // ideal sensors, fitted over 10..30 °C
  cal.temperature =
      calib::TemperatureModel{.t0_C = 20,
                              .source = calib::TemperatureModel::Source::kFitted,
                              .min_C = 10,
                              .max_C = 30};
  auto run = [&](double sd_bias, double temp_C) {
    for (calib::SensorCalibration& s : cal.sensors)
      s.temp_stddev = std::array<double, 6>{1e-7, 1e-7, 1e-7, sd_bias, sd_bias, sd_bias};
    if (sd_bias == 0)
      for (calib::SensorCalibration& s : cal.sensors) s.temp_stddev.reset();
    Processor p(rig);
    p.SetCalibration(cal, "t");
    std::vector<TensorFrame> out;
    p.Process(FrameAt(temp_C), &out);
    return out.at(0);
  };
  // σ 0.01 nT/°C and 0.1 ppm/°C: 0.21 nT predicted 20 °C from T₀ in 50 000 nT.
  TensorFrame f = run(0.01, 40);
  ASSERT_TRUE(f.temp_error_nT);
  const double expected =
      20 * std::sqrt(3 * 0.01 * 0.01 / 3 + 50000.0 * 50000 * 3 * 1e-14 / 5);
  EXPECT_NEAR(*f.temp_error_nT, expected, 1e-3 * expected);
  EXPECT_NEAR(*f.temp_C, 40, 0.05);
  EXPECT_FALSE(f.temp_out_of_range) << "10 °C beyond, but predicted well below 0.5 nT";
  f = run(0.03, 40);  // 0.61 nT predicted
  EXPECT_GT(*f.temp_error_nT, 0.5);
  EXPECT_TRUE(f.temp_out_of_range);
  f = run(0.03, 31);  // just beyond the range: 0.34 nT predicted
  EXPECT_LT(*f.temp_error_nT, 0.5);
  EXPECT_FALSE(f.temp_out_of_range);
  f = run(0.2, 25);  // inside the range nothing is an extrapolation
  EXPECT_GT(*f.temp_error_nT, 0.5);
  EXPECT_FALSE(f.temp_out_of_range);
  f = run(0, 34);  // without σ: the range and its 5 °C margin
  EXPECT_FALSE(f.temp_error_nT);
  EXPECT_FALSE(f.temp_out_of_range);
  f = run(0, 36);
  EXPECT_TRUE(f.temp_out_of_range);
}

}  // namespace
}  // namespace tensorcal::rig
