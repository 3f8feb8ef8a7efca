// The files of docs/formats.md: parsing errors name file, line and column; round trips.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <Eigen/SVD>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <regex>

#include "calib/method_table.h"
#include "formats/atomic_file.h"
#include "formats/calibration_json.h"
#include "formats/posture_csv.h"
#include "formats/scenario_toml.h"
#include "sim/scenario.h"

namespace tensorcal::formats {
namespace {

using ::testing::HasSubstr;

const char* kHeader =
    "posture,time_s,tmi_nT,s1_x_nT,s1_y_nT,s1_z_nT,s2_x_nT,s2_y_nT,s2_z_nT,s3_x_nT,"
    "s3_y_nT,s3_z_nT,s4_x_nT,s4_y_nT,s4_z_nT";
const char* kRow = "1,0,55000,1,2,3,4,5,6,7,8,9,10,11,12";

TEST(PostureCsv, ReadsCommentsOptionalColumnsAndWarnsOfUnknownOnes) {
  const std::string text = std::string("# a comment\n") + kHeader +
                           ",ref_x_nT,ref_y_nT,ref_z_nT,colour\n" + kRow + ",7,8,9,red\n";
  const Result<PostureFile> f = ParsePostureCsv(text, "p.csv");
  ASSERT_TRUE(f) << f.error();
  ASSERT_EQ(f->postures.size(), 1u);
  EXPECT_EQ(f->postures[0].raw[3].z(), 12);
  ASSERT_TRUE(f->postures[0].ref);
  EXPECT_EQ(f->postures[0].ref->y(), 8);
  ASSERT_EQ(f->warnings.size(), 1u);
  EXPECT_THAT(f->warnings[0], HasSubstr("p.csv:2:19: unknown column 'colour'"));
}

TEST(PostureCsv, MissingColumnNamesFileLineAndColumn) {
  std::string h = kHeader;
  h = h.substr(0, h.rfind(','));  // drop s4_z_nT
  const Result<PostureFile> f = ParsePostureCsv("#x\n" + h + "\n", "p.csv");
  ASSERT_FALSE(f);
  EXPECT_EQ(f.error(), "p.csv:2: missing required column 's4_z_nT'");
}

TEST(PostureCsv, TextInANumberNamesLineAndColumn) {
  const std::string text =
      std::string(kHeader) + "\n" + kRow + "\n1,0,55000,1,2,abc,4,5,6,7,8,9,10,11,12\n";
  const Result<PostureFile> f = ParsePostureCsv(text, "p.csv");
  ASSERT_FALSE(f);
  EXPECT_EQ(f.error(), "p.csv:3:6: column 's1_z_nT': 'abc' is not a number");
}

TEST(PostureCsv, NanAndInfinityAreRejected) {
  for (const char* bad : {"nan", "inf", "-inf", "1e999"}) {
    const std::string text =
        std::string(kHeader) + "\n1,0,55000,1,2,3,4,5,6,7," + bad + ",9,10,11,12\n";
    const Result<PostureFile> f = ParsePostureCsv(text, "p.csv");
    ASSERT_FALSE(f) << bad;
    EXPECT_THAT(f.error(), HasSubstr("p.csv:2:11: column 's3_y_nT'"));
  }
}

TEST(PostureCsv, ShortRowsEmptyFilesAndDuplicateColumnsAreErrors) {
  Result<PostureFile> f = ParsePostureCsv(std::string(kHeader) + "\n1,2,3\n", "p.csv");
  ASSERT_FALSE(f);
  EXPECT_THAT(f.error(), HasSubstr("p.csv:2: expected 15 fields"));
  f = ParsePostureCsv("# only a comment\n", "e.csv");
  ASSERT_FALSE(f);
  EXPECT_THAT(f.error(), HasSubstr("e.csv: no header row"));
  f = ParsePostureCsv(std::string(kHeader) + ",tmi_nT\n", "d.csv");
  ASSERT_FALSE(f);
  EXPECT_THAT(f.error(), HasSubstr("d.csv:1:16: column 'tmi_nT' appears twice"));
  f = ParsePostureCsv(std::string(kHeader) + "\n1.5,0,55000,1,2,3,4,5,6,7,8,9,10,11,12\n",
                      "i.csv");
  ASSERT_FALSE(f);
  EXPECT_THAT(f.error(), HasSubstr("i.csv:2:1: column 'posture'"));
}

TEST(PostureCsv, WriteThenReadRoundTrips) {
  const sim::SimulatedSet set = sim::Simulate(sim::Scenario(), 1);
  const Result<PostureFile> f =
      ParsePostureCsv(FormatPostureCsv(set.postures, "made\nby test"), "r.csv");
  ASSERT_TRUE(f) << f.error();
  ASSERT_EQ(f->postures.size(), set.postures.size());
  EXPECT_TRUE(f->warnings.empty());
  for (size_t k = 0; k < set.postures.size(); ++k) {
    EXPECT_EQ(f->postures[k].id, set.postures[k].id);
    for (int n = 0; n < 4; ++n) {
      EXPECT_LT((f->postures[k].raw[n] - set.postures[k].raw[n]).norm(), 1e-5);
    }
    EXPECT_LT((*f->postures[k].attitude - *set.postures[k].attitude).norm(), 1e-7);
  }
}

calib::Calibration SomeCalibration() {
  const sim::SimulatedSet set = sim::Simulate(sim::Scenario(), 2);
  return *calib::Calibrate(set.postures, calib::CalibrationOptions());
}

TEST(CalibrationJson, RoundTripsEveryParameterAndTheVerdict) {
  const calib::Calibration c = SomeCalibration();
  const std::string text =
      FormatCalibrationJson({c, "2026-12-13T00:00:00Z", "fnv1a64:0"});
  EXPECT_THAT(text, HasSubstr("\"format\": \"tensorcal-calibration/1\""));
  EXPECT_THAT(text, HasSubstr("\"verdict\": \"pass\""));
  const Result<CalibrationFile> f = ParseCalibrationJson(text, "c.json");
  ASSERT_TRUE(f) << f.error();
  for (int n = 0; n < 4; ++n) {
    const auto a = c.sensors[n].params.ToArray(), b = f->cal.sensors[n].params.ToArray();
    for (int j = 0; j < 12; ++j)
      EXPECT_NEAR(a[j], b[j], 1e-12 * std::max(1.0, std::abs(a[j])));
    ASSERT_TRUE(f->cal.sensors[n].stddev);
  }
  EXPECT_TRUE(f->cal.quality.pass);
  EXPECT_EQ(f->cal.method, calib::Method::kJoint);
  EXPECT_EQ(f->input_digest, "fnv1a64:0");
}

// The frame each method's output is in, as calibration.json has always said it
// (now from calib's method table, which has a row for every method).
TEST(CalibrationJson, EveryMethodNamesTheFrameOfItsOutput) {
  const std::map<calib::Method, std::string> frame = {
      {calib::Method::kArtificial, "artificial-reference"},
      {calib::Method::kVector, "platform"},
      {calib::Method::kTwoStep, "artificial-reference"},
      {calib::Method::kFirstOrder, "artificial-reference"},
      {calib::Method::kSingleSensor, "sensor-1"},
      {calib::Method::kJoint, "artificial-reference"}};
  calib::Calibration c = SomeCalibration();
  for (calib::Method m : calib::AllMethods()) {
    EXPECT_EQ(calib::RowOf(m).method, m) << calib::MethodName(m);
    c.method = m;
    const nlohmann::json j =
        nlohmann::json::parse(FormatCalibrationJson({c, "2026-12-13T00:00:00Z", ""}));
    EXPECT_EQ(j["frame"], frame.at(m)) << calib::MethodName(m);
    EXPECT_EQ(j["method"], calib::MethodName(m));
  }
}

TEST(CalibrationJson, UnknownFormatAndMalformedFilesAreRejected) {
  const calib::Calibration c = SomeCalibration();
  std::string text = FormatCalibrationJson({c, "", ""});
  const std::string v2 =
      std::regex_replace(text, std::regex("calibration/1"), "calibration/2");
  Result<CalibrationFile> f = ParseCalibrationJson(v2, "c.json");
  ASSERT_FALSE(f);
  EXPECT_THAT(f.error(), HasSubstr("c.json: unknown format 'tensorcal-calibration/2'"));
  f = ParseCalibrationJson("{\"format\": \"tensorcal-calibration/1\"", "t.json");
  ASSERT_FALSE(f);
  EXPECT_THAT(f.error(), HasSubstr("t.json: not valid JSON"));
  std::string no_cx = text;
  const size_t at = no_cx.find("\"cx\"", no_cx.find("\"sensors\""));
  no_cx.replace(at, 4, "\"cq\"");
  f = ParseCalibrationJson(no_cx, "m.json");
  ASSERT_FALSE(f);
  EXPECT_THAT(f.error(), HasSubstr("sensor 1 lacks 'cx'"));
}

TEST(CalibrationJson, UnknownMembersAreIgnored) {
  std::string text = FormatCalibrationJson({SomeCalibration(), "", ""});
  text.insert(1, "\"future_member\": {\"x\": 1},");
  EXPECT_TRUE(ParseCalibrationJson(text, "c.json"));
}

TEST(ScenarioToml, ReadsEveryTableAndOverridesPresets) {
  const char* text = R"(
seed = 9
presets = "ideal"
[field]
total_nT = 50000
inclination_deg = 45
[noise]
sensor_nT = 0.5
adc_lsb_nT = 0.3
[drift]
rate_nT_per_h = 10
[plan]
builtin = "experiment"
[[plan.step]]
kind = "fixed"
roll_deg = 10
[outliers]
fraction = 0.1
kick_nT = [10, 20]
[[sensor]]
id = 2
cx = 1.1
theta_deg = 2
)";
  const Result<ScenarioFile> f = ParseScenarioToml(text, "s.toml");
  ASSERT_TRUE(f) << f.error();
  EXPECT_EQ(*f->seed, 9u);
  EXPECT_EQ(f->scenario.total_nT, 50000);
  EXPECT_EQ(f->scenario.plan.size(), 3u);
  EXPECT_EQ(f->scenario.sensors[1].c.x(), 1.1);
  EXPECT_NEAR(f->scenario.sensors[1].theta, 2 * calib::kDeg, 1e-15);
  EXPECT_EQ(f->scenario.sensors[0].c.x(), 1.0);  // "ideal"
  EXPECT_EQ(f->scenario.kick_nT[1], 20);
  EXPECT_EQ(sim::Simulate(f->scenario, 1).postures.size(), 137u);
}

TEST(ScenarioToml, UnknownKeysAndWrongTypesNameLineAndKey) {
  Result<ScenarioFile> f =
      ParseScenarioToml("[noise]\nsensor_nT = 1\nsensr_nT = 2\n", "s.toml");
  ASSERT_FALSE(f);
  EXPECT_EQ(f.error(), "s.toml:3: noise.sensr_nT: unknown key");
  f = ParseScenarioToml("[field]\ntotal_nT = \"big\"\n", "s.toml");
  ASSERT_FALSE(f);
  EXPECT_EQ(f.error(), "s.toml:2: field.total_nT: expected a number");
  f = ParseScenarioToml("[[sensor]]\nid = 5\n", "s.toml");
  ASSERT_FALSE(f);
  EXPECT_THAT(f.error(), HasSubstr("sensor.id: expected id = 1..4"));
  f = ParseScenarioToml("[field\n", "s.toml");
  ASSERT_FALSE(f);
  EXPECT_THAT(f.error(), HasSubstr("s.toml:1:"));
}

}  // namespace
}  // namespace tensorcal::formats

namespace tensorcal::formats {
namespace {

class AtomicFile : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() /
           ("tensorcal-atomic-" + std::to_string(getpid()));
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }
  std::filesystem::path dir_;
};

TEST_F(AtomicFile, ReplacesAFileWholeAndLeavesNoTemporaries) {
  const std::string f = (dir_ / "a.txt").string();
  ASSERT_TRUE(WriteFileAtomic(f, "one"));
  ASSERT_TRUE(WriteFileAtomic(f, "two"));
  EXPECT_EQ(*ReadFile(f), "two");
  EXPECT_EQ(std::distance(std::filesystem::directory_iterator(dir_), {}), 1);
}

TEST_F(AtomicFile, WritesThroughASymlinkAndIntoDevices) {
  const std::string real = (dir_ / "real.txt").string(),
                    link = (dir_ / "link.txt").string();
  ASSERT_TRUE(WriteFileAtomic(real, "old"));
  std::filesystem::create_symlink(real, link);
  ASSERT_TRUE(WriteFileAtomic(link, "new"));
  EXPECT_TRUE(std::filesystem::is_symlink(link));
  EXPECT_EQ(*ReadFile(real), "new");
  ASSERT_TRUE(WriteFileAtomic("/dev/null", "discarded"));
  EXPECT_TRUE(std::filesystem::is_character_file("/dev/null"));
}

TEST_F(AtomicFile, AMissingFolderIsAnErrorNamingThePath) {
  const Status s = WriteFileAtomic((dir_ / "no" / "x.json").string(), "x");
  ASSERT_FALSE(s);
  EXPECT_THAT(s.error(), HasSubstr("no/x.json: cannot create a temporary file"));
}

TEST(CalibrationJson, JointSiteGradientAndNoiseRoundTrip) {
  sim::Scenario s;
  s.gradient_nT_per_m = sim::RandomGradient(20, 3);
  calib::CalibrationOptions o;
  o.method = calib::Method::kJoint;
  const calib::Calibration c = *calib::Calibrate(sim::Simulate(s, 2).postures, o);
  ASSERT_TRUE(c.site && c.site->stddev);
  const std::string text = FormatCalibrationJson({c, "", ""});
  EXPECT_THAT(text, HasSubstr("\"gradient_nT_per_m\": ["));
  EXPECT_THAT(text, HasSubstr("\"gradient_stddev_nT_per_m\": ["));
  EXPECT_THAT(text, HasSubstr("\"noise_nT\": "));
  EXPECT_THAT(text, HasSubstr("\"warnings\": ["));
  const Result<CalibrationFile> f = ParseCalibrationJson(text, "c.json");
  ASSERT_TRUE(f) << f.error();
  EXPECT_EQ(f->cal.method, calib::Method::kJoint);
  ASSERT_TRUE(f->cal.site && f->cal.site->stddev);
  EXPECT_TRUE(f->cal.site->estimated);
  EXPECT_NEAR((f->cal.site->g_L - c.site->g_L).norm(), 0, 1e-9);
  EXPECT_NEAR((*f->cal.site->stddev - *c.site->stddev).norm(), 0, 1e-9);
  EXPECT_EQ(f->cal.quality.warnings, c.quality.warnings);
  for (int n = 0; n < 4; ++n) {
    ASSERT_TRUE(f->cal.sensors[n].noise_nT);
    EXPECT_DOUBLE_EQ(*f->cal.sensors[n].noise_nT, *c.sensors[n].noise_nT);
  }
}

TEST(ScenarioToml, SiteGradientAndPerSensorNoise) {
  Result<ScenarioFile> f = ParseScenarioToml(
      "[site]\ngradient_nT_per_m = [12, -5, 8, -5, -7, 3, 8, 3, -5]\n"
      "[noise]\nsensor_each_nT = [0.3, 0.3, 0.3, 5]\n",
      "s.toml");
  ASSERT_TRUE(f) << f.error();
  EXPECT_EQ(f->scenario.gradient_nT_per_m(0, 2), 8);
  EXPECT_EQ(f->scenario.gradient_nT_per_m(2, 2), -5);
  ASSERT_TRUE(f->scenario.sensor_noise_each_nT);
  EXPECT_EQ((*f->scenario.sensor_noise_each_nT)[3], 5);
  f = ParseScenarioToml("[site]\ngradient_magnitude_nT_per_m = 20\ngradient_seed = 4\n",
                        "s.toml");
  ASSERT_TRUE(f) << f.error();
  EXPECT_NEAR(f->scenario.gradient_nT_per_m.jacobiSvd().singularValues()(0), 20, 1e-9);
  f = ParseScenarioToml("[site]\ngradient_nT_per_m = [1, 0, 0, 0, 1, 0, 0, 0, 1]\n",
                        "s.toml");
  ASSERT_FALSE(f);
  EXPECT_THAT(f.error(), HasSubstr("trace-free"));
  f = ParseScenarioToml("[noise]\n\nsensor_each_nT = [1, 2]\n", "s.toml");
  ASSERT_FALSE(f);
  EXPECT_EQ(f.error(), "s.toml:3: noise.sensor_each_nT: expected 4 numbers");
  for (const char* name : {"sim-uniform", "sim-gradient-20", "sim-gradient-50-experiment",
                           "sim-noisy-head", "sim-paper"}) {
    const Result<ScenarioFile> ex = ReadScenarioToml(std::string(TENSORCAL_TEST_DATA) +
                                                     "/../../config/" + name + ".toml");
    EXPECT_TRUE(ex) << name << ": " << ex.error();
  }
}

// A [temperature] profile and the sensors' true coefficients, and the
// simulated rig's scenario with them; a bad value names its line and key.
TEST(ScenarioToml, ATemperatureProfileAndTrueCoefficientsPerSensor) {
  Result<ScenarioFile> f = ParseScenarioToml(
      "[temperature]\nreference_C = 18\nstart_C = 10\nramp_C_per_h = 4\n"
      "steps = [[600, 5], [1200, -2]]\nhead_offset_C = [0, 0.5, -0.5, 1]\n"
      "[[sensor]]\nid = 2\nscale_ppm_per_C = [20, -10, 5]\nbias_nT_per_C = [0.5, 0, "
      "-1]\n",
      "s.toml");
  ASSERT_TRUE(f) << f.error();
  ASSERT_TRUE(f->scenario.temperature);
  const sim::TemperatureProfile& t = *f->scenario.temperature;
  EXPECT_EQ(t.reference_C, 18);
  EXPECT_DOUBLE_EQ(t.At(3, 1800), 10 + 2 + 5 - 2 + 1);  // ramp, both steps, offset
  EXPECT_DOUBLE_EQ(t.At(0, 599), 10 + 4 * 599 / 3600.0);
  EXPECT_NEAR(f->scenario.sensors[1].temp.scale_per_C.x(), 20e-6, 1e-15);
  EXPECT_EQ(f->scenario.sensors[1].temp.bias_nT_per_C.z(), -1);
  EXPECT_TRUE(f->scenario.sensors[0].temp.IsZero());
  EXPECT_FALSE(
      ParseScenarioToml("[noise]\nsensor_nT = 1\n", "s.toml")->scenario.temperature);
  f = ParseScenarioToml("[temperature]\nstart_C = 10\nramp_C = 4\n", "s.toml");
  ASSERT_FALSE(f);
  EXPECT_EQ(f.error(), "s.toml:3: temperature.ramp_C: unknown key");
  f = ParseScenarioToml("[temperature]\n\nhead_offset_C = [1, 2]\n", "s.toml");
  ASSERT_FALSE(f);
  EXPECT_THAT(f.error(), HasSubstr("s.toml:3: temperature.head_offset_C: expected 4"));
  f = ParseScenarioToml("[temperature]\nsteps = [[600]]\n", "s.toml");
  ASSERT_FALSE(f);
  EXPECT_THAT(f.error(),
              HasSubstr("s.toml:2: temperature.steps: expected [from_s, add_C]"));
  f = ParseScenarioToml("[[sensor]]\nid = 1\nbias_nT_per_C = [1, 2]\n", "s.toml");
  ASSERT_FALSE(f);
  EXPECT_EQ(f.error(), "s.toml:3: sensor.bias_nT_per_C: expected 3 numbers");
  const Result<ScenarioFile> rig = ReadScenarioToml(std::string(TENSORCAL_TEST_DATA) +
                                                    "/../../config/sim-temperature.toml");
  ASSERT_TRUE(rig) << rig.error();
  EXPECT_TRUE(rig->scenario.temperature);
}

}  // namespace
}  // namespace tensorcal::formats

namespace tensorcal::formats {
namespace {

// A simulated set whose heads ramp 10 → 30 °C, each head a little apart.
sim::SimulatedSet DriftingSet() {
  sim::Scenario s;
  s.plan = {{sim::PlanStep::Kind::kRandom, 'z', 0, 300, calib::Vec3::Zero()}};
  for (int n = 0; n < 4; ++n) {
    s.sensors[n].temp.scale_per_C = calib::Vec3(10e-6 * (n + 1), -20e-6, 5e-6);
    s.sensors[n].temp.bias_nT_per_C = calib::Vec3(0.5, -0.25 * n, 0.75);
  }
  sim::TemperatureProfile t;
  t.start_C = 10;
  t.ramp_C_per_h = 20.0 / (300 * s.seconds_per_posture / 3600.0);
  t.head_offset_C = {0, 0.5, -0.5, 0.25};
  s.temperature = t;
  return sim::Simulate(s, 4);
}

TEST(PostureCsv, PerHeadTemperaturesRoundTripAndComeAsFourOrNone) {
  const sim::SimulatedSet set = DriftingSet();
  const std::string text = FormatPostureCsv(set.postures);
  EXPECT_THAT(text.substr(0, text.find('\n')),
              HasSubstr(",temp_C,s1_temp_C,s2_temp_C,s3_temp_C,s4_temp_C"));
  const Result<PostureFile> f = ParsePostureCsv(text, "t.csv");
  ASSERT_TRUE(f) << f.error();
  for (size_t k = 0; k < set.postures.size(); ++k) {
    ASSERT_TRUE(f->postures[k].head_temp_c);
    for (int n = 0; n < 4; ++n) {
      EXPECT_NEAR((*f->postures[k].head_temp_c)[n], (*set.postures[k].head_temp_c)[n],
                  1e-6);
    }
    EXPECT_NEAR(*f->postures[k].temp_c, *set.postures[k].temp_c, 1e-6);
  }
  // Per-head columns alone: temp_C is their mean.
  const Result<PostureFile> g = ParsePostureCsv(
      std::string(kHeader) + ",s1_temp_C,s2_temp_C,s3_temp_C,s4_temp_C\n" + kRow +
          ",10,11,12,13\n",
      "h.csv");
  ASSERT_TRUE(g) << g.error();
  EXPECT_DOUBLE_EQ(*g->postures[0].temp_c, 11.5);
  EXPECT_DOUBLE_EQ((*g->postures[0].head_temp_c)[3], 13);
  const Result<PostureFile> three = ParsePostureCsv(
      std::string(kHeader) + ",s1_temp_C,s2_temp_C,s4_temp_C\n" + kRow + ",10,11,13\n",
      "three.csv");
  ASSERT_FALSE(three);
  EXPECT_THAT(three.error(), HasSubstr("three.csv:1"));
  EXPECT_THAT(three.error(), HasSubstr("'s3_temp_C' is missing"));
  const Result<PostureFile> bad = ParsePostureCsv(
      std::string(kHeader) + ",s1_temp_C,s2_temp_C,s3_temp_C,s4_temp_C\n" + kRow +
          ",10,11,warm,13\n",
      "bad.csv");
  ASSERT_FALSE(bad);
  EXPECT_THAT(bad.error(), HasSubstr("bad.csv:2"));
  EXPECT_THAT(bad.error(), HasSubstr("column 's3_temp_C': 'warm' is not a number"));
}

TEST(CalibrationJson, TemperatureModelRoundTripsWithItsStddevRangeAndSource) {
  const sim::SimulatedSet set = DriftingSet();
  const Result<calib::Calibration> c =
      calib::Calibrate(set.postures, calib::CalibrationOptions());
  ASSERT_TRUE(c) << c.error();
  ASSERT_TRUE(c->temperature);
  const std::string text = FormatCalibrationJson({*c, "", ""});
  EXPECT_THAT(text, HasSubstr("\"temperature\": {"));
  EXPECT_THAT(text, HasSubstr("\"scale_ppm_per_C\": ["));
  EXPECT_THAT(text, HasSubstr("\"source\": \"fitted\""));
  const Result<CalibrationFile> f = ParseCalibrationJson(text, "t.json");
  ASSERT_TRUE(f) << f.error();
  ASSERT_TRUE(f->cal.temperature);
  EXPECT_EQ(f->cal.temperature->source, calib::TemperatureModel::Source::kFitted);
  EXPECT_DOUBLE_EQ(f->cal.temperature->t0_C, c->temperature->t0_C);
  EXPECT_DOUBLE_EQ(f->cal.temperature->min_C, c->temperature->min_C);
  EXPECT_DOUBLE_EQ(f->cal.temperature->max_C, c->temperature->max_C);
  for (int n = 0; n < 4; ++n) {
    const calib::TemperatureCoeffs& a = c->sensors[n].params.temp;
    const calib::TemperatureCoeffs& b = f->cal.sensors[n].params.temp;
    EXPECT_LT((a.scale_per_C - b.scale_per_C).norm(), 1e-15);
    EXPECT_LT((a.bias_nT_per_C - b.bias_nT_per_C).norm(), 1e-12);
    ASSERT_TRUE(f->cal.sensors[n].temp_stddev);
    for (int j = 0; j < 6; ++j) {
      EXPECT_NEAR((*f->cal.sensors[n].temp_stddev)[j], (*c->sensors[n].temp_stddev)[j],
                  1e-12 * std::max(1.0, (*c->sensors[n].temp_stddev)[j]));
    }
  }
  // The reference's own drift σ, which every sensor's coefficients share.
  EXPECT_THAT(text, HasSubstr("\"common_stddev\": {"));
  ASSERT_TRUE(c->temperature->common_stddev && f->cal.temperature->common_stddev);
  for (int j = 0; j < 6; ++j) {
    EXPECT_GT((*c->temperature->common_stddev)[j], 0);
    EXPECT_NEAR((*f->cal.temperature->common_stddev)[j],
                (*c->temperature->common_stddev)[j],
                1e-12 * (*c->temperature->common_stddev)[j]);
  }
  // The same text again: a round trip loses nothing the writer writes.
  EXPECT_EQ(FormatCalibrationJson(*f), text);
  // Without temperatures the file has no temperature member at all.
  calib::PostureSet plain = set.postures;
  for (calib::Posture& p : plain) p.temp_c.reset(), p.head_temp_c.reset();
  const Result<calib::Calibration> none =
      calib::Calibrate(plain, calib::CalibrationOptions());
  ASSERT_TRUE(none);
  EXPECT_THAT(FormatCalibrationJson({*none, "", ""}),
              ::testing::Not(HasSubstr("temperature")));
  // A calibration's temperature model serves as a lab model.
  const Result<LabTemperature> lab = ParseTemperatureModelJson(text, "t.json");
  ASSERT_TRUE(lab) << lab.error();
  EXPECT_EQ((*lab)[2].scale_per_C, c->sensors[2].params.temp.scale_per_C);
}

TEST(TemperatureModelJson, ReadsTheLabFormatAndNamesTheFileOnErrors) {
  std::string text = R"({"format": "tensorcal-temperature/1", "sensors": [
    {"id": 1, "scale_ppm_per_C": [12, 15, 9], "bias_nT_per_C": [0.3, -0.2, 0.5]},
    {"id": 2, "scale_ppm_per_C": [1, 2, 3], "bias_nT_per_C": [0, 0, 0]},
    {"id": 3, "scale_ppm_per_C": [1, 2, 3], "bias_nT_per_C": [0, 0, 0]},
    {"id": 4, "scale_ppm_per_C": [1, 2, 3], "bias_nT_per_C": [0, 0, 1]}]})";
  const Result<LabTemperature> lab = ParseTemperatureModelJson(text, "lab.json");
  ASSERT_TRUE(lab) << lab.error();
  EXPECT_NEAR((*lab)[0].scale_per_C.y(), 15e-6, 1e-18);
  EXPECT_DOUBLE_EQ((*lab)[3].bias_nT_per_C.z(), 1);
  const std::string two = std::regex_replace(text, std::regex("\\[1, 2, 3\\]"), "[1, 2]");
  Result<LabTemperature> bad = ParseTemperatureModelJson(two, "lab.json");
  ASSERT_FALSE(bad);
  EXPECT_THAT(bad.error(), HasSubstr("lab.json: malformed temperature model"));
  bad = ParseTemperatureModelJson(R"({"format": "x/1"})", "x.json");
  ASSERT_FALSE(bad);
  EXPECT_THAT(bad.error(), HasSubstr("x.json: format 'x/1' is neither"));
}

}  // namespace
}  // namespace tensorcal::formats
