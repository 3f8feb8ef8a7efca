// Poor but valid posture sets: every method returns a calibration that fails its
// gates and says why, never an error. An error is for input that cannot be read
// (or fewer postures than the method's minimum); a set that cannot determine the
// parameters is a finding the operator must see in the verdict and the report.
//
// The property test draws random degenerate plans (seeded: a failure names the
// case, and Draw(case) rebuilds it): rotations about one axis, about two, a small
// cone of tilts all round in yaw, a dozen postures about one axis, each with
// random presets, noise and site gradient, and some with the platform angles
// missing or one head dead (constant output).
#include <glog/logging.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>
#include <regex>
#include <sstream>

#include "calib/calibrate.h"
#include "sim/scenario.h"
#include "tests/cli_runner.h"
#include "tests/sim_helpers.h"
#include "tests/temp_dir.h"

namespace tensorcal::calib {
namespace {

using sim::PlanStep;
using ::testing::HasSubstr;

std::string Joined(const Quality& q) {
  std::string s;
  for (const std::string& r : q.reasons) s += r + "\n";
  return s;
}

enum class Family { kOneAxis, kTwoAxes, kCone, kDozen };
constexpr int kFamilies = 4;

struct Degenerate {
  Family family = Family::kOneAxis;
  sim::SimulatedSet set;
  std::string name;  // what was drawn, for the failure message
};

char Axis(std::mt19937_64& g) { return "xyz"[g() % 3]; }

// The plan of a family. Every one leaves some parameters undetermined for the
// methods that calibrate against the total field.
std::vector<PlanStep> DrawPlan(Family f, std::mt19937_64& g, std::ostream& name) {
  std::uniform_real_distribution<double> step(4, 30), cone(0.5, 4), unit(-1, 1);
  std::uniform_int_distribution<int> count(12, 48);
  switch (f) {
    case Family::kOneAxis: {
      const char a = Axis(g);
      const double s = step(g);
      const int n = count(g);
      name << "one axis " << a << " " << n << "×" << s << "°";
      return {{PlanStep::Kind::kSweep, a, s, n, Vec3::Zero()}};
    }
    case Family::kTwoAxes: {
      const char a = Axis(g), b = a == 'x' ? 'y' : a == 'y' ? 'z' : 'x';
      const int n = count(g) / 2 + 6;
      name << "two axes " << a << "," << b << " 2×" << n;
      return {{PlanStep::Kind::kSweep, a, 360.0 / n, n, Vec3::Zero()},
              {PlanStep::Kind::kSweep, b, 360.0 / n, n, Vec3::Zero()}};
    }
    case Family::kCone: {  // yaw all round, roll and pitch within ±c°
      const double c = cone(g);
      const int n = count(g);
      name << "cone ±" << c << "° " << n;
      std::vector<PlanStep> p;
      for (int k = 0; k < n; ++k) {
        const Vec3 att(c * unit(g), c * unit(g), 180 * unit(g));
        p.push_back({PlanStep::Kind::kFixed, 'z', 0, 1, att});
      }
      return p;
    }
    case Family::kDozen: {
      const char a = Axis(g);
      const double s = step(g);
      name << "dozen about " << a << " ×" << s << "°";
      return {{PlanStep::Kind::kSweep, a, s, 12, Vec3::Zero()}};
    }
  }
  return {};
}

Degenerate Draw(uint64_t seed) {
  std::mt19937_64 g(seed);
  Degenerate d;
  d.family = static_cast<Family>(g() % kFamilies);
  std::ostringstream name;
  name << "case " << seed << ": ";
  sim::Scenario s;
  s.plan = DrawPlan(d.family, g, name);
  s.sensors = testing::RandomPresets(seed);
  s.sensor_noise_nT = std::uniform_real_distribution<double>(0.2, 3)(g);
  s.tmi_noise_nT = 0.1;
  if (g() % 2) s.gradient_nT_per_m = sim::RandomGradient(30, seed);
  const bool no_angles = g() % 4 == 0;
  const int dead = g() % 5 == 0 ? static_cast<int>(g() % kSensors) : -1;
  d.set = sim::Simulate(s, seed);
  for (Posture& p : d.set.postures) {
    if (no_angles) p.attitude.reset();
    if (dead >= 0) p.raw[dead] = d.set.postures[0].raw[dead];
  }
  name << (no_angles ? ", no angles" : "")
       << (dead >= 0 ? ", head " + std::to_string(dead + 1) + " dead" : "");
  d.name = name.str();
  return d;
}

constexpr int kCases = 400;

TEST(Degenerate, EveryMethodGivesAFailingVerdictWithReasonsNeverAnError) {
  // Ceres logs every rank-deficient covariance it declines; the verdicts already
  // say the parameters are undetermined (the CLI and the daemon silence it too).
  FLAGS_minloglevel = google::GLOG_FATAL;
  const auto t0 = std::chrono::steady_clock::now();
  int calibrations = 0;
  std::vector<std::string> broken;  // every calibration that breaks the property
  for (uint64_t seed = 1; seed <= kCases; ++seed) {
    const Degenerate d = Draw(seed);
    for (Method m : AllMethods()) {
      // Two circles of field directions do determine an affine fit against given
      // vectors: two axes are poor postures only for the methods that calibrate
      // against the total field.
      if (m == Method::kVector && d.family == Family::kTwoAxes) continue;
      CalibrationOptions o;
      o.method = m;
      const Result<Calibration> c = Calibrate(d.set.postures, o);
      ++calibrations;
      const std::string what = d.name + ", method " + std::string(MethodName(m)) + ": ";
      if (!c) {
        broken.push_back(what + "error: " + c.error());
      } else if (c->quality.pass || c->quality.reasons.empty()) {
        broken.push_back(what + "passed");
      }
    }
  }
  std::string list;
  for (size_t k = 0; k < broken.size() && k < 20; ++k) list += broken[k] + "\n";
  EXPECT_TRUE(broken.empty()) << broken.size() << " of " << calibrations
                              << " calibrations broke the property:\n"
                              << list;
  const double s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf("%d degenerate plans, %d calibrations in %.1f s\n", kCases, calibrations,
              s);
}

// A reason with its values (numbers with a decimal point) taken out: the same
// gate of the same sensor failed by two solutions.
std::string Gate(const std::string& reason) {
  static const std::regex kValue(R"([-+]?[0-9]+\.[0-9]+(e[-+]?[0-9]+)?)");
  return std::regex_replace(reason, kValue, "#");
}

struct JointCase {
  const char* name;
  std::vector<PlanStep> plan;
  bool angles = true;
  int dead = -1;       // 0-based sensor whose output is held constant
  bool singular;       // the joint problem itself is singular
  const char* held{};  // in the joint's reason naming what it held
};

std::vector<PlanStep> Cone(double deg, int n) {
  std::mt19937_64 g(11);
  std::uniform_real_distribution<double> u(-1, 1);
  std::vector<PlanStep> p;
  for (int k = 0; k < n; ++k) {
    p.push_back(
        {PlanStep::Kind::kFixed, 'z', 0, 1, Vec3(deg * u(g), deg * u(g), 180 * u(g))});
  }
  return p;
}

// The joint method on each kind of poor set: a failing verdict whose reasons
// include every gate the artificial method (its start) fails on the same set, and,
// where the joint problem is singular, which parameters it held.
TEST(Degenerate, JointNamesWhatThePosturesLeaveUndeterminedAndHidesNoReason) {
  const std::vector<PlanStep> z36 = {{PlanStep::Kind::kSweep, 'z', 10, 36, Vec3::Zero()}};
  const JointCase cases[] = {
      {"one axis", z36, true, -1, true, "iz"},
      {"two axes",
       {{PlanStep::Kind::kSweep, 'z', 20, 18, Vec3::Zero()},
        {PlanStep::Kind::kSweep, 'x', 20, 18, Vec3::Zero()}},
       true,
       -1,
       false},
      {"small cone", Cone(1.5, 30), true, -1, true, "iz"},
      {"a dozen about y",
       {{PlanStep::Kind::kSweep, 'y', 25, 12, Vec3::Zero()}},
       true,
       -1,
       true,
       "sensor 1"},
      {"one head dead", sim::PaperPlan(), true, 1, true,
       "sensor 2 (every parameter: its output is constant)"},
      {"no platform angles", z36, false, -1, true, "iz"},
  };
  for (const JointCase& k : cases) {
    SCOPED_TRACE(k.name);
    sim::Scenario s;
    s.plan = k.plan;
    sim::SimulatedSet set = sim::Simulate(s, 21);
    for (Posture& p : set.postures) {
      if (!k.angles) p.attitude.reset();
      if (k.dead >= 0) p.raw[k.dead] = set.postures[0].raw[k.dead];
    }
    CalibrationOptions o;
    o.method = Method::kJoint;
    const Result<Calibration> joint = Calibrate(set.postures, o);
    o.method = Method::kArtificial;
    const Result<Calibration> art = Calibrate(set.postures, o);
    ASSERT_TRUE(joint) << joint.error();
    ASSERT_TRUE(art) << art.error();
    EXPECT_FALSE(joint->quality.pass);
    EXPECT_FALSE(art->quality.pass);
    const std::string reasons = Joined(joint->quality);
    std::printf("%s, joint:\n%s", k.name, reasons.c_str());
    EXPECT_THAT(reasons, ::testing::Not(HasSubstr("the joint fit failed")));
    if (k.singular) {
      EXPECT_THAT(reasons, HasSubstr("the joint problem is singular: the postures do "
                                     "not determine "));
      EXPECT_THAT(reasons, HasSubstr(k.held));
    }
    std::string gates;
    for (const std::string& r : joint->quality.reasons) gates += Gate(r) + "\n";
    for (const std::string& r : art->quality.reasons) {
      EXPECT_THAT(gates, HasSubstr(Gate(r)))
          << "the artificial method's reason is hidden";
    }
  }
}

// Where the joint fit cannot fit at all — the Ceres oracle solves the full
// problem, reduced fit or not, and a dozen postures about y without angles turn a
// forward map singular — the calibration is the artificial solution it started
// from, and the verdict says so besides every reason of that solution.
TEST(Degenerate, AJointFitThatFailsFallsBackToTheArtificialSolution) {
  FLAGS_minloglevel = google::GLOG_FATAL;  // Ceres' linear solver failures
  sim::Scenario s;
  s.plan = {{PlanStep::Kind::kSweep, 'y', 25, 12, Vec3::Zero()}};
  sim::SimulatedSet set = sim::Simulate(s, 1);
  for (Posture& p : set.postures) p.attitude.reset();
  CalibrationOptions o;
  o.joint.ceres_solver = true;
  const Result<Calibration> joint = Calibrate(set.postures, o);
  o.method = Method::kArtificial;
  const Result<Calibration> art = Calibrate(set.postures, o);
  ASSERT_TRUE(joint) << joint.error();
  ASSERT_TRUE(art) << art.error();
  EXPECT_EQ(joint->method, Method::kJoint);
  EXPECT_FALSE(joint->quality.pass);
  EXPECT_FALSE(joint->site);  // no joint solution, so no site gradient
  EXPECT_THAT(Joined(joint->quality),
              HasSubstr("the joint fit failed (sensor 1: the joint fit's forward map "
                        "became singular): the calibration is the artificial method's "
                        "solution it started from"));
  for (int n = 0; n < kSensors; ++n) {
    const auto a = art->sensors[n].params.ToArray();
    const auto j = joint->sensors[n].params.ToArray();
    for (int p = 0; p < kSensorParams; ++p) EXPECT_DOUBLE_EQ(j[p], a[p]);
  }
  for (const std::string& r : art->quality.reasons) {
    EXPECT_THAT(Joined(joint->quality), HasSubstr(r));
  }
}

// The user's report: 36 postures about Z through the CLI, default method. Exit 3,
// the failing calibration written with its reasons, and a report made from it.
TEST(Degenerate, CliOneAxisSetExits3WritesTheCalibrationAndItsReport) {
  namespace fs = std::filesystem;
  testing::TempDir tmp("degenerate");
  auto tc = [&tmp](const std::string& args) {
    const testing::CommandResult r = testing::Tensorcal(args, tmp.path());
    return std::make_pair(r.code, r.all());
  };
  auto read = [&tmp](const std::string& name) {
    std::ifstream in(tmp.path() / name);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
  };
  const std::string config = std::string(TENSORCAL_TEST_DATA) + "/../../config/";
  auto [code, out] = tc("simulate --config " + config + "sim-one-axis.toml --out z.csv");
  ASSERT_EQ(code, 0) << out;
  std::tie(code, out) = tc("calibrate --postures z.csv --out c.json");
  EXPECT_EQ(code, 3) << out;
  EXPECT_THAT(out, HasSubstr("verdict: fail"));
  EXPECT_THAT(out, ::testing::Not(HasSubstr("tensorcal: error")));
  ASSERT_TRUE(fs::exists(tmp.path() / "c.json"));
  const nlohmann::json j = nlohmann::json::parse(read("c.json"));
  EXPECT_EQ(j["method"], "joint");
  EXPECT_EQ(j["quality"]["verdict"], "fail");
  std::vector<std::string> reasons;
  for (const auto& r : j["quality"]["reasons"]) reasons.push_back(r.get<std::string>());
  ASSERT_FALSE(reasons.empty());
  EXPECT_EQ(reasons[0].find("postures do not span the sphere"), 0u) << reasons[0];
  EXPECT_THAT(reasons[0], HasSubstr("rotations about one axis"));
  std::string all;
  for (const std::string& r : reasons) all += r + "\n";
  EXPECT_THAT(all, HasSubstr("ill-conditioned"));
  EXPECT_THAT(all, HasSubstr("the joint problem is singular"));
  std::tie(code, out) = tc("report --calibration c.json --postures z.csv --out r.html");
  ASSERT_EQ(code, 0) << out;
  const std::string html = read("r.html");
  EXPECT_THAT(html, HasSubstr("postures do not span the sphere"));
  EXPECT_THAT(html, HasSubstr("the joint problem is singular"));
}

}  // namespace
}  // namespace tensorcal::calib
