// The `tensorcal` command end to end, as an operator runs it.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <regex>
#include <sstream>

#include "calib/calibrate.h"
#include "formats/calibration_json.h"
#include "formats/posture_csv.h"
#include "sim/scenario.h"
#include "tests/cli_runner.h"
#include "tests/temp_dir.h"

namespace tensorcal {
namespace {

using ::testing::HasSubstr;
namespace fs = std::filesystem;

struct CliRun {
  int code = -1;
  std::string out;  // stdout and stderr together
};

class Cli : public ::testing::Test {
 protected:
  CliRun Tc(const std::string& args) {
    const testing::CommandResult r = testing::Tensorcal(args, dir_);
    return {r.code, r.all()};
  }
  std::string Read(const std::string& name) {
    std::ifstream in(dir_ / name);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
  }
  void Write(const std::string& name, const std::string& text) {
    std::ofstream(dir_ / name) << text;
  }
  bool Exists(const std::string& name) { return fs::exists(dir_ / name); }
  // The paper's posture set with one line replaced (1-based, counting the comment).
  void PaperWithLine(int line, const std::string& text) {
    ASSERT_EQ(Tc("simulate --paper --out p.csv").code, 0);
    std::istringstream in(Read("p.csv"));
    std::string l, out;
    for (int k = 1; std::getline(in, l); ++k) out += (k == line ? text : l) + "\n";
    Write("bad.csv", out);
  }

  testing::TempDir tmp_{"cli"};
  const fs::path& dir_ = tmp_.path();
};

TEST_F(Cli, SimulateCalibrateApplyCompare) {
  CliRun r = Tc("simulate --paper --out p.csv --seed 3");
  ASSERT_EQ(r.code, 0) << r.out;
  r = Tc("calibrate --postures p.csv --out c.json");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_THAT(r.out, HasSubstr("verdict: pass"));
  const nlohmann::json j = nlohmann::json::parse(Read("c.json"));
  EXPECT_EQ(j["format"], "tensorcal-calibration/1");
  EXPECT_EQ(j["method"], "joint");
  EXPECT_EQ(j["postures"], 183);
  EXPECT_EQ(j["sensors"].size(), 4u);
  EXPECT_EQ(j["sensors"][3]["id"], 4);
  EXPECT_NEAR(j["sensors"][0]["cx"].get<double>(), 1.312, 0.001);
  EXPECT_EQ(j["quality"]["verdict"], "pass");
  EXPECT_TRUE(j["fit"]["converged"].get<bool>());
  EXPECT_EQ(j["fit"]["tmi_rmse_nT"].size(), 4u);
  EXPECT_GT(j["sensors"][0]["stddev"]["ix_nT"].get<double>(), 0);
  EXPECT_THAT(j["input_digest"].get<std::string>(), HasSubstr("fnv1a64:"));

  r = Tc("apply --calibration c.json --postures p.csv --out corr.csv");
  ASSERT_EQ(r.code, 0) << r.out;
  std::istringstream corr(Read("corr.csv"));
  std::string header, first;
  std::getline(corr, header);
  std::getline(corr, first);
  EXPECT_EQ(header.rfind("posture,time_s,b1_x_nT,b1_y_nT,b1_z_nT,", 0), 0u);
  EXPECT_THAT(header,
              HasSubstr(",bo_x_nT,bo_y_nT,bo_z_nT,tmi_nT,Bxx,Bxy,Bxz,Byx,Byy,Byz,Bzz"));
  std::vector<double> v;
  std::stringstream cells(first);
  for (std::string c; std::getline(cells, c, ',');) v.push_back(std::stod(c));
  ASSERT_EQ(v.size(), 2u + 12 + 4 + 7);
  EXPECT_NEAR(v[17], 55000, 5);  // tmi_nT of the centre, within noise of the field
  for (int k = 18; k < 25; ++k) EXPECT_LT(std::abs(v[k]), 20) << "tensor column " << k;

  r = Tc("compare --postures p.csv --presets paper");
  ASSERT_EQ(r.code, 0) << r.out;
  for (const char* s :
       {"Table 1. TMI RMSE", "Table 2.", "Table 3.", "| joint |", "| artificial |",
        "| first-order |", "| Oracle (presets) |", "| Before calibration |"}) {
    EXPECT_THAT(r.out, HasSubstr(s));
  }
}

TEST_F(Cli, JointFitsTheSiteGradientOfAnExampleScenario) {
  const std::string config = std::string(TENSORCAL_TEST_DATA) + "/../../config/";
  CliRun r = Tc("simulate --config " + config + "sim-gradient-20.toml --out g.csv");
  ASSERT_EQ(r.code, 0) << r.out;
  r = Tc("calibrate --postures g.csv --out g.json --method joint");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_THAT(r.out, HasSubstr("site gradient nT/m (L, estimated)"));
  EXPECT_THAT(r.out, HasSubstr("warning: site gradient of "));
  const nlohmann::json j = nlohmann::json::parse(Read("g.json"));
  EXPECT_EQ(j["method"], "joint");
  ASSERT_TRUE(j["site"]["gradient_estimated"].get<bool>());
  ASSERT_EQ(j["site"]["gradient_nT_per_m"].size(), 3u);
  ASSERT_EQ(j["site"]["gradient_stddev_nT_per_m"].size(), 3u);
  // The trace of the estimated gradient is zero by construction, its size ~20.
  double trace = 0, largest = 0;
  for (int k = 0; k < 3; ++k) {
    trace += j["site"]["gradient_nT_per_m"][k][k].get<double>();
    for (int c = 0; c < 3; ++c) {
      largest =
          std::max(largest, std::abs(j["site"]["gradient_nT_per_m"][k][c].get<double>()));
    }
  }
  EXPECT_NEAR(trace, 0, 1e-9);
  EXPECT_GT(largest, 5);
  EXPECT_LT(largest, 20.5);
  for (int n = 0; n < 4; ++n)
    EXPECT_NEAR(j["sensors"][n]["noise_nT"].get<double>(), 1, 0.15);
  r = Tc("report --calibration g.json --postures g.csv --out g.html");
  ASSERT_EQ(r.code, 0) << r.out;
  const std::string html = Read("g.html");
  EXPECT_THAT(html, HasSubstr("Site gradient and sensor noise"));
  EXPECT_THAT(html, HasSubstr("id=\"warnings\""));
}

TEST_F(Cli, ScenarioFileAndSeedAreHonoured) {
  Write("s.toml",
        "seed = 4\n[plan]\nbuiltin = \"experiment\"\n[noise]\nsensor_nT = 0.5\n");
  ASSERT_EQ(Tc("simulate --config s.toml --out a.csv").code, 0);
  ASSERT_EQ(Tc("simulate --config s.toml --out b.csv --seed 4").code, 0);
  ASSERT_EQ(Tc("simulate --config s.toml --out c.csv --seed 5").code, 0);
  EXPECT_EQ(Read("a.csv"), Read("b.csv"));
  EXPECT_NE(Read("a.csv"), Read("c.csv"));
  const auto f = formats::ReadPostureCsv((dir_ / "a.csv").string());
  ASSERT_TRUE(f);
  EXPECT_EQ(f->postures.size(), 136u);
  const CliRun r = Tc("calibrate --postures a.csv --out c.json --method two-step");
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_EQ(nlohmann::json::parse(Read("c.json"))["method"], "two-step");
}

TEST_F(Cli, MissingColumnIsAnErrorNamingFileLineAndColumn) {
  PaperWithLine(2, "posture,time_s,tmi_nT,s1_x_nT,s1_y_nT,s1_z_nT");
  const CliRun r = Tc("calibrate --postures bad.csv --out c.json");
  EXPECT_EQ(r.code, 1);
  EXPECT_THAT(r.out, HasSubstr("bad.csv:2: missing required column 's2_x_nT'"));
  EXPECT_FALSE(Exists("c.json"));
}

TEST_F(Cli, NanAndTextInNumbersAreErrorsNamingTheirCell) {
  PaperWithLine(5, "3,20,55000,1,2,3,4,NaN,6,7,8,9,10,11,12,0,0,0,0,0,0");
  CliRun r = Tc("calibrate --postures bad.csv --out c.json");
  EXPECT_EQ(r.code, 1);
  EXPECT_THAT(r.out, HasSubstr("bad.csv:5:8: column 's2_y_nT': 'NaN' is not finite"));
  PaperWithLine(7, "5,40,fifty,1,2,3,4,5,6,7,8,9,10,11,12,0,0,0,0,0,0");
  r = Tc("apply --calibration nothing.json --postures bad.csv --out o.csv");
  EXPECT_EQ(r.code, 1);
  EXPECT_THAT(r.out, HasSubstr("nothing.json: cannot open"));
  r = Tc("calibrate --postures bad.csv --out c.json");
  EXPECT_EQ(r.code, 1);
  EXPECT_THAT(r.out, HasSubstr("bad.csv:7:3: column 'tmi_nT': 'fifty' is not a number"));
  EXPECT_FALSE(Exists("c.json"));
  EXPECT_FALSE(Exists("o.csv"));
}

TEST_F(Cli, TooFewPosturesIsAnError) {
  ASSERT_EQ(Tc("simulate --paper --out p.csv").code, 0);
  std::istringstream in(Read("p.csv"));
  std::string l, out;
  for (int k = 0; k < 11 && std::getline(in, l); ++k) out += l + "\n";  // 9 postures
  Write("few.csv", out);
  const CliRun r = Tc("calibrate --postures few.csv --out c.json");
  EXPECT_EQ(r.code, 1);
  EXPECT_THAT(
      r.out,
      HasSubstr("few.csv: method joint needs at least 10 postures, the file has 9"));
  EXPECT_FALSE(Exists("c.json"));
}

TEST_F(Cli, OneAxisPostureSetFailsItsGatesAndNeverReplacesAGoodCalibration) {
  Write("z.toml",
        "[plan]\nbuiltin = \"none\"\n[[plan.step]]\nkind = \"sweep\"\naxis = \"z\"\n"
        "step_deg = 10\ncount = 36\n");
  ASSERT_EQ(Tc("simulate --config z.toml --out z.csv").code, 0);
  ASSERT_EQ(Tc("simulate --paper --out p.csv").code, 0);
  ASSERT_EQ(Tc("calibrate --postures p.csv --out c.json").code, 0);
  const std::string good = Read("c.json");
  CliRun r = Tc("calibrate --postures z.csv --out c.json");
  EXPECT_EQ(r.code, 3);
  EXPECT_THAT(r.out, HasSubstr("verdict: fail"));
  EXPECT_THAT(r.out, HasSubstr("do not span the sphere"));
  EXPECT_EQ(Read("c.json"), good);  // the passing calibration is untouched
  ASSERT_TRUE(Exists("c.failed.json"));
  EXPECT_EQ(nlohmann::json::parse(Read("c.failed.json"))["quality"]["verdict"], "fail");
  // With no good calibration in the way, the failed one is written where asked.
  r = Tc("calibrate --postures z.csv --out new.json");
  EXPECT_EQ(r.code, 3);
  EXPECT_EQ(nlohmann::json::parse(Read("new.json"))["quality"]["reasons"][0]
                .get<std::string>()
                .find("postures do not span the sphere"),
            0u);
}

TEST_F(Cli, ReversedAxisIsAWiringFaultNamingTheSensor) {
  ASSERT_EQ(Tc("simulate --paper --out p.csv").code, 0);
  std::istringstream in(Read("p.csv"));
  std::string l, out;
  for (int k = 0; std::getline(in, l); ++k) {
    if (k >= 2) {  // negate s4_x (column 13)
      std::vector<std::string> c;
      std::stringstream ss(l);
      for (std::string x; std::getline(ss, x, ',');) c.push_back(x);
      c[12] = c[12][0] == '-' ? c[12].substr(1) : "-" + c[12];
      l.clear();
      for (size_t j = 0; j < c.size(); ++j) l += (j ? "," : "") + c[j];
    }
    out += l + "\n";
  }
  Write("w.csv", out);
  const CliRun r = Tc("calibrate --postures w.csv --out c.json");
  EXPECT_EQ(r.code, 1);
  EXPECT_THAT(r.out, HasSubstr("sensor 4: det G < 0"));
  EXPECT_FALSE(Exists("c.json"));
}

TEST_F(Cli, UnknownCalibrationFormatIsRejected) {
  ASSERT_EQ(Tc("simulate --paper --out p.csv").code, 0);
  Write("c.json", "{\"format\": \"someone-else/3\"}");
  const CliRun r = Tc("apply --calibration c.json --postures p.csv --out o.csv");
  EXPECT_EQ(r.code, 1);
  EXPECT_THAT(r.out, HasSubstr("c.json: unknown format 'someone-else/3'"));
  EXPECT_FALSE(Exists("o.csv"));
}

TEST_F(Cli, BadScenarioAndUnknownMethodAreErrors) {
  Write("s.toml", "[noise]\nsensor = 1\n");
  CliRun r = Tc("simulate --config s.toml --out p.csv");
  EXPECT_EQ(r.code, 1);
  EXPECT_THAT(r.out, HasSubstr("s.toml:2: noise.sensor: unknown key"));
  EXPECT_FALSE(Exists("p.csv"));
  ASSERT_EQ(Tc("simulate --paper --out p.csv").code, 0);
  r = Tc("calibrate --postures p.csv --out c.json --method best");
  EXPECT_EQ(r.code, 1);
  EXPECT_THAT(r.out, HasSubstr("unknown method 'best'"));
}

}  // namespace
}  // namespace tensorcal

namespace tensorcal {
namespace {

// A posture file of one rig whose heads ramp from `from_C` to `to_C`.
std::string Session(int seed, double from_C, double to_C, int postures = 500) {
  sim::Scenario s;
  s.plan = {{sim::PlanStep::Kind::kRandom, 'z', 0, postures, calib::Vec3::Zero()}};
  for (int n = 0; n < 4; ++n) {
    s.sensors[n].temp.scale_per_C = calib::Vec3(8e-6 * (n + 1), -25e-6, 15e-6);
    s.sensors[n].temp.bias_nT_per_C = calib::Vec3(0.6, -0.2 * n, 0.9);
  }
  sim::TemperatureProfile t;
  t.start_C = from_C;
  t.ramp_C_per_h = (to_C - from_C) / (postures * s.seconds_per_posture / 3600.0);
  s.temperature = t;
  return formats::FormatPostureCsv(sim::Simulate(s, seed).postures);
}

// The posture CSV without its temp_C column (the last one Session writes).
std::string WithoutTemperature(const std::string& csv) {
  std::istringstream in(csv);
  std::string l, out;
  while (std::getline(in, l)) out += l.substr(0, l.rfind(',')) + "\n";
  return out;
}

TEST_F(Cli, SessionsAtDifferentTemperaturesCalibrateTogetherAndApplyNeedsATemperature) {
  Write("cool.csv", Session(1, 10, 20));
  // A kicked sensor in posture 17 of the second file: its id names the file.
  std::string warm = Session(2, 20, 30);
  const size_t at = warm.find("\n17,");
  const size_t s1x = warm.find(',', warm.find(',', warm.find(',', at + 1) + 1) + 1) + 1;
  const size_t end = warm.find(',', s1x);
  warm.replace(s1x, end - s1x, std::to_string(std::stod(warm.substr(s1x)) + 3000));
  Write("warm.csv", warm);
  CliRun r = Tc("calibrate --postures cool.csv warm.csv --out c.json");
  ASSERT_EQ(r.code, 0) << r.out;
  const nlohmann::json j = nlohmann::json::parse(Read("c.json"));
  EXPECT_EQ(j["postures"], 1000);
  EXPECT_EQ(j["outliers"], nlohmann::json::array({2000017}));
  const nlohmann::json& t = j["sensors"][2]["temperature"];
  EXPECT_EQ(t["source"], "fitted");
  EXPECT_NEAR(t["t0_C"].get<double>(), 20, 0.2);
  EXPECT_NEAR(t["scale_ppm_per_C"][0].get<double>(), 24, 1.5);
  EXPECT_NEAR(t["bias_nT_per_C"][1].get<double>(), -0.4, 0.1);
  EXPECT_GT(t["stddev"]["scale_ppm_per_C"][0].get<double>(), 0);
  EXPECT_NEAR(t["range_C"][0].get<double>(), 10, 0.1);
  EXPECT_NEAR(t["range_C"][1].get<double>(), 30, 0.1);

  // The report: the coefficients ± σ, and the TMI error against temperature with
  // and without the compensation (worst at the ends of the range without it).
  r = Tc("report --calibration c.json --postures cool.csv warm.csv --out r.html");
  ASSERT_EQ(r.code, 0) << r.out;
  const std::string html = Read("r.html");
  EXPECT_THAT(html, HasSubstr("<h2 id=\"temperature\">Temperature</h2>"));
  EXPECT_THAT(html, HasSubstr("fitted with the other parameters"));
  EXPECT_THAT(html, HasSubstr("<td class=\"l\">k_cx (ppm/°C)</td><td>"));
  const std::string table = html.substr(html.find("<table id=\"temperature-tmi\">"));
  const std::regex row(R"(<td>(\d+)</td><td>([0-9.]+)</td><td>([0-9.]+)</td></tr>)");
  std::vector<std::array<double, 2>> rows;
  for (auto it = std::sregex_iterator(table.begin(),
                                      table.begin() + table.find("</table>"), row);
       it != std::sregex_iterator(); ++it) {
    rows.push_back({std::stod((*it)[2]), std::stod((*it)[3])});
  }
  ASSERT_EQ(rows.size(), 5u);
  for (const auto& [without, with] : {rows.front(), rows.back()}) {
    EXPECT_GT(without, 4 * with);
    EXPECT_LT(with, 1.5);
  }

  // apply: the temperature columns when there, else --temperature, else an error.
  Write("at25.csv", Session(3, 25, 25, 50));
  Write("bare.csv", WithoutTemperature(Read("at25.csv")));
  r = Tc("apply --calibration c.json --postures bare.csv --out x.csv");
  EXPECT_EQ(r.code, 1);
  EXPECT_THAT(r.out, HasSubstr("bare.csv: posture 1 has no temperature"));
  EXPECT_THAT(r.out, HasSubstr("--temperature"));
  EXPECT_FALSE(Exists("x.csv"));
  ASSERT_EQ(Tc("apply --calibration c.json --postures at25.csv --out a.csv").code, 0);
  ASSERT_EQ(Tc("apply --calibration c.json --postures bare.csv --temperature 25 --out "
               "b.csv")
                .code,
            0);
  ASSERT_EQ(Tc("apply --calibration c.json --postures bare.csv --temperature 5 --out "
               "c5.csv")
                .code,
            0);
  EXPECT_EQ(Read("a.csv"), Read("b.csv"));
  EXPECT_NE(Read("a.csv"), Read("c5.csv"));
  // With a temperature model the rows end in the predicted error and the flag:
  // at 25 °C inside the range, at 5 °C beyond it, flagged by the limit asked for.
  const std::string inside = Read("a.csv");
  EXPECT_THAT(inside, HasSubstr(",Bzz,temp_predicted_error_nT,temp_out_of_range\n"));
  const auto flags = [](const std::string& csv) {
    std::vector<std::pair<double, int>> out;  // predicted error, flag per row
    std::istringstream in(csv);
    std::string line;
    std::getline(in, line);
    while (std::getline(in, line)) {
      const size_t flag = line.rfind(','), err = line.rfind(',', flag - 1);
      out.push_back({std::stod(line.substr(err + 1, flag - err - 1)),
                     std::stoi(line.substr(flag + 1))});
    }
    return out;
  };
  const auto cal = formats::ParseCalibrationJson(Read("c.json"), "c.json");
  ASSERT_TRUE(cal) << cal.error();
  const calib::TemperatureErrorModel model(cal->cal);
  ASSERT_TRUE(model.has_prediction());
  const auto worst = [&model](double temp_C) {  // every head at temp_C, 55 000 nT
    double e = 0;
    for (int n = 0; n < calib::kSensors; ++n)
      e = std::max(e, model.Predicted(n, temp_C, 55000));
    return e;
  };
  for (const auto& [err, flag] : flags(inside)) {
    EXPECT_EQ(flag, 0);
    EXPECT_NEAR(err, worst(25), 0.01 * worst(25) + 1e-6);
  }
  r =
      Tc("apply --calibration c.json --postures bare.csv --temperature 5 "
         "--max-temperature-error 0 --out f.csv");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_THAT(r.out, HasSubstr("warning: 50 of 50 postures are beyond the calibrated "
                               "range"));
  for (const auto& [err, flag] : flags(Read("f.csv"))) {
    EXPECT_EQ(flag, 1);
    EXPECT_NEAR(err, worst(5), 0.01 * worst(5));
    EXPECT_GT(err, worst(25));
  }
  r =
      Tc("apply --calibration c.json --postures bare.csv --temperature 5 "
         "--max-temperature-error 1000 --out g.csv");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_THAT(r.out, ::testing::Not(HasSubstr("warning")));
  for (const auto& [err, flag] : flags(Read("g.csv"))) EXPECT_EQ(flag, 0);
}

TEST_F(Cli, ASessionAtOneTemperatureHoldsTheCoefficientsOrTakesTheLabModel) {
  Write("flat.csv", Session(4, 22, 22));
  CliRun r = Tc("calibrate --postures flat.csv --out c.json");
  ASSERT_EQ(r.code, 0) << r.out;
  EXPECT_THAT(r.out, HasSubstr("warning: head 1 spans only 0.0 °C"));
  nlohmann::json j = nlohmann::json::parse(Read("c.json"));
  EXPECT_EQ(j["sensors"][0]["temperature"]["source"], "held-zero");
  EXPECT_THAT(j["sensors"][0]["temperature"]["why"].get<std::string>(),
              HasSubstr("held at zero"));
  EXPECT_EQ(j["sensors"][0]["temperature"]["scale_ppm_per_C"][0], 0.0);
  Write("lab.json", R"({"format": "tensorcal-temperature/1", "sensors": [
    {"id": 1, "scale_ppm_per_C": [8, -25, 15], "bias_nT_per_C": [0.6, 0, 0.9]},
    {"id": 2, "scale_ppm_per_C": [16, -25, 15], "bias_nT_per_C": [0.6, -0.2, 0.9]},
    {"id": 3, "scale_ppm_per_C": [24, -25, 15], "bias_nT_per_C": [0.6, -0.4, 0.9]},
    {"id": 4, "scale_ppm_per_C": [32, -25, 15], "bias_nT_per_C": [0.6, -0.6, 0.9]}]})");
  r = Tc("calibrate --postures flat.csv --temperature-model lab.json --out l.json");
  ASSERT_EQ(r.code, 0) << r.out;
  j = nlohmann::json::parse(Read("l.json"));
  EXPECT_EQ(j["sensors"][3]["temperature"]["source"], "lab");
  EXPECT_EQ(j["sensors"][3]["temperature"]["scale_ppm_per_C"][0], 32.0);
  Write("broken.json", R"({"format": "tensorcal-temperature/1", "sensors": []})");
  r = Tc("calibrate --postures flat.csv --temperature-model broken.json --out b.json");
  EXPECT_EQ(r.code, 1);
  EXPECT_THAT(r.out, HasSubstr("broken.json: 'sensors' must be an array of 4 objects"));
}

}  // namespace
}  // namespace tensorcal
