// Buried targets through the path a survey team takes: a tensorcald config with
// [[sim.target]] recorded by `tensorcal record-sim --config`, a calibration from
// a simulated session (not the truth), `tensorcal replay` to NetCDF, then
// `tensorcal targets` to GeoJSON, read back as QGIS would (GDAL's ogrinfo).
// Over several seeds and random rigs, with the oracle (the buried dipoles) and
// the Cramér–Rao bound of each target beside.
#include <gtest/gtest.h>
#include <netcdf.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>

#include "cli_runner.h"
#include "drivers/gnss/gnss.h"
#include "formats/targets_file.h"
#include "locate/local_frame.h"
#include "locate/locate.h"
#include "rig/survey_track.h"
#include "sim/survey_world.h"
#include "temp_dir.h"

namespace tensorcal {
namespace {

using testing::TempDir;
using testing::Tensorcal;

constexpr double kLat0 = 52.0, kLon0 = 5.0;
const std::string kScenario =
    std::string(TENSORCAL_SOURCE_DIR) + "/config/sim-gradient-20.toml";

struct Truth {
  calib::Vec3 p;  // ENU, m (U < 0)
  calib::Vec3 m;  // A·m²
  // At the closest approach of a line: ‖G‖_F / (3 σ_G), with σ_G = √2 σ / d the
  // noise of one frame's tensor component (the scenario's 1 nT, 0.5 m).
  double snr = 0;
};

// A survey of `lines` lines `length` m long, 2 m apart, at 2 m/s and 500 Hz, with
// targets at random depths (0.3–2 m) and moments (0.1–5 A·m², any direction),
// each within 3 m of a line and 8 m from the others along the lines.
std::string SurveyToml(uint64_t seed, int lines, double length,
                       std::vector<Truth>* truth) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  std::ostringstream t;
  t.precision(12);
  t << "[adc]\ndriver = \"sim\"\nrate_hz = 500\nsim_scenario = \"" << kScenario << "\"\n"
    << "[gnss]\ndriver = \"sim\"\nsim_line_length_m = " << length
    << "\nsim_line_spacing_m = 2\nsim_speed_m_s = 2\nsim_rate_hz = 10\n"
    << "[geometry]\nheight_m = 0.4\n";
  const locate::LocalFrame f(kLat0, kLon0);
  for (double north = 8; north <= length - 8; north += 8) {
    const double depth = 0.3 + 1.7 * u(rng);
    const double size =
        std::exp(std::log(0.1) + (std::log(5.0) - std::log(0.1)) * u(rng));
    calib::Vec3 m(u(rng) - 0.5, u(rng) - 0.5, u(rng) - 0.5);
    m = m.normalized() * size;
    const double east = -1 + (2.0 * (lines - 1) + 2) * u(rng);  // within 1 m of the band
    const double line = std::clamp(std::round(east / 2) * 2, 0.0, 2.0 * (lines - 1));
    const calib::Vec3 p(east, north, -depth);
    const double g = locate::DipoleGradient(calib::Vec3(line, north, 0.4), p, m).norm();
    truth->push_back({p, m, g / (3 * std::sqrt(2.0) * 1.0 / 0.5)});
    const auto [lat, lon] = f.ToLatLon(east, north);
    t << "[[sim.target]]\nlat = " << lat << "\nlon = " << lon << "\ndepth_m = " << depth
      << "\nmoment_Am2 = [" << m.x() << ", " << m.y() << ", " << m.z() << "]\n";
  }
  return t.str();
}

struct Found {
  std::vector<formats::TargetRecord> targets;
  std::string nc, geojson;
};

// The whole path for one survey; ASSERTs inside abort the caller's test.
void RunSurvey(const TempDir& dir, uint64_t seed, const std::string& toml, double seconds,
               Found* out) {
  const auto d = dir.path() / std::to_string(seed);
  std::filesystem::create_directories(d);
  std::ofstream(d / "survey.toml") << toml;
  auto r =
      Tensorcal("simulate --config '" + kScenario + "' --seed " + std::to_string(seed) +
                " --out '" + (d / "postures.csv").string() + "'");
  ASSERT_EQ(r.code, 0) << r.all();
  r = Tensorcal("calibrate --postures '" + (d / "postures.csv").string() + "' --out '" +
                (d / "cal.json").string() + "'");
  ASSERT_EQ(r.code, 0) << r.all();
  r = Tensorcal("record-sim --config '" + (d / "survey.toml").string() + "' --seconds " +
                std::to_string(seconds) + " --seed " + std::to_string(seed) + " --out '" +
                (d / "day.tcap").string() + "'");
  ASSERT_EQ(r.code, 0) << r.all();
  out->nc = (d / "day.nc").string();
  r = Tensorcal("replay --capture '" + (d / "day.tcap").string() + "' --calibration '" +
                (d / "cal.json").string() + "' --format netcdf --out '" + out->nc + "'");
  ASSERT_EQ(r.code, 0) << r.all();
  out->geojson = (d / "day.geojson").string();
  r = Tensorcal("targets --netcdf '" + out->nc + "' --out '" + out->geojson + "'");
  ASSERT_EQ(r.code, 0) << r.all();
  auto back = formats::ReadTargetsGeoJson(out->geojson);
  ASSERT_TRUE(back) << back.error();
  out->targets = *back;
}

calib::Vec3 Enu(const formats::TargetRecord& r) {
  return locate::LocalFrame(kLat0, kLon0)
      .ToEnu(r.lat_deg, r.lon_deg, r.target.position_enu.z());
}

// The survey world: the rig level along its track, each sensor's field at its
// own position, never a point gradient times the baseline.
TEST(SurveyWorld, EachSensorSeesTheEarthTheGradientAndEveryDipoleAtItsOwnPosition) {
  sim::Scenario s;
  s.gradient_nT_per_m = sim::RandomGradient(20, 3);
  sim::SurveyWorld w;
  w.pattern.line_length_m = 20;
  w.height_m = 0.4;
  const locate::LocalFrame f(w.pattern.origin_lat_deg, w.pattern.origin_lon_deg);
  const calib::Vec3 p(0.1, 5, -1.0), m(0.3, 0.5, -0.8);
  const auto [lat, lon] = f.ToLatLon(p.x(), p.y());
  w.targets.push_back({lat, lon, 1.0, m});
  const double t = 2.5;  // 5 m north along the first line (heading 0)
  const auto b = sim::FieldsInPlatform(s, w, t);
  const calib::Mat3 l_enu = locate::LevelToEnu();
  const calib::Vec3 earth =
      sim::TotalFieldAt(s, t) * calib::EarthField(1.0, s.inclination_deg * calib::kDeg,
                                                  s.declination_deg * calib::kDeg);
  for (int n = 0; n < 4; ++n) {
    const calib::Vec3 at = calib::Vec3(0, 5, 0.4) + l_enu * locate::SensorOffset(n, 0.5);
    const calib::Vec3 want_l = earth + s.gradient_nT_per_m * (l_enu * at) +
                               l_enu * locate::DipoleField(at, p, m);
    EXPECT_LT((b[n] - want_l).norm(), 1e-7) << "sensor " << n + 1;  // heading 0: P = L
  }
  // On the way back (heading 180°) the platform x axis points south.
  const double back = (20 + 10 + 15) / 2.0;  // line 2, 5 m from its end, going south
  ASSERT_NEAR(sim::SurveyAt(w.pattern, back).track_deg, 180, 1e-9);
  sim::SurveyWorld empty = w;
  empty.targets.clear();
  sim::Scenario flat;
  const auto e = sim::FieldsInPlatform(flat, empty, back);
  const calib::Vec3 e_l =
      calib::EarthField(flat.total_nT, flat.inclination_deg * calib::kDeg,
                        flat.declination_deg * calib::kDeg);
  EXPECT_LT((e[0] - calib::Rz(M_PI).transpose() * e_l).norm(), 1e-6);
  // At 1 m range over a 0.5 m baseline the finite difference is not the point
  // gradient: tens of per cent apart, which is why the world is evaluated per sensor.
  const calib::Vec3 r(0, 0, 0.4), q(0, 0, -0.6);
  const calib::Mat3 g = locate::DipoleGradient(r, q, m);
  const calib::Vec3 fd = (locate::DipoleField(r + calib::Vec3(0.25, 0, 0), q, m) -
                          locate::DipoleField(r - calib::Vec3(0.25, 0, 0), q, m)) /
                         0.5;
  EXPECT_GT((fd - g.col(0)).norm() / g.col(0).norm(), 0.1);
  // And the analytic gradient is the derivative of the field.
  const double h = 1e-6;
  for (int j = 0; j < 3; ++j) {
    const calib::Vec3 dj = calib::Vec3::Unit(j) * h;
    const calib::Vec3 num =
        (locate::DipoleField(r + dj, q, m) - locate::DipoleField(r - dj, q, m)) / (2 * h);
    EXPECT_LT((num - g.col(j)).norm(), 1e-4 * g.norm());
  }
}

// The daemon holds the simulated survey while a calibration session turns the
// platform: the rig stands where it was (no speed to report, so no course and
// no heading), then drives on from there, its pattern's time less the held time.
TEST(SurveyWorld, AHeldSurveyStandsStillThenDrivesOnFromWhereItStood) {
  sim::SurveyPattern o;
  o.speed_m_s = 2;
  auto hold = std::make_shared<sim::SurveyHold>();
  o.hold = hold;
  hold->Hold(3);
  hold->Hold(5);  // already held: nothing
  EXPECT_EQ(hold->SurveyTime(10), 3);
  hold->Release(12);
  hold->Release(20);  // not held: nothing
  EXPECT_EQ(hold->SurveyTime(2), 2);
  EXPECT_EQ(hold->SurveyTime(7), 3);
  EXPECT_EQ(hold->SurveyTime(50), 41);
  EXPECT_TRUE(hold->HeldAt(11.9));
  EXPECT_FALSE(hold->HeldAt(12));
  const sim::SurveyPoint standing = sim::SurveyAt(o, 8), moving = sim::SurveyAt(o, 14);
  EXPECT_FALSE(standing.moving);
  EXPECT_TRUE(moving.moving);
  EXPECT_NEAR(standing.north_m, 6, 1e-9);  // 3 s at 2 m/s, then held
  EXPECT_NEAR(moving.north_m, 10, 1e-9);   // 5 s of driving: 3 before, 2 after
  const drivers::gnss::Tpv fix =
      drivers::gnss::SimFix(drivers::gnss::SimGnssOptions{o}, 8, 0, {});
  EXPECT_EQ(fix.speed_m_s, 0);
}

TEST(Targets, RecordSimOfAConfigIsTheSameForTheSameSeedAndCarriesTheHeight) {
  const TempDir dir("targets-same");
  std::vector<Truth> truth;
  std::ofstream(dir.path() / "s.toml") << SurveyToml(3, 1, 20, &truth);
  std::string bytes[2];
  for (int k = 0; k < 2; ++k) {
    const auto out = dir.path() / ("c" + std::to_string(k) + ".tcap");
    const auto r =
        Tensorcal("record-sim --config '" + (dir.path() / "s.toml").string() +
                  "' --seconds 2 --seed 4 --rate 400 --out '" + out.string() + "'");
    ASSERT_EQ(r.code, 0) << r.all();
    EXPECT_NE(r.err.find("800 frames"), std::string::npos) << r.err;  // --rate overrides
    std::ifstream in(out, std::ios::binary);
    bytes[k].assign(std::istreambuf_iterator<char>(in), {});
  }
  EXPECT_GT(bytes[0].size(), 1000u);
  EXPECT_EQ(bytes[0], bytes[1]);
  // Replayed, every frame has its position, the heading of the first line
  // (north) and the rig's height.
  const std::string nc = (dir.path() / "c.nc").string();
  auto r = Tensorcal("replay --capture '" + (dir.path() / "c0.tcap").string() +
                     "' --format netcdf --out '" + nc + "'");
  ASSERT_EQ(r.code, 0) << r.all();
  int ncid = -1;
  ASSERT_EQ(nc_open(nc.c_str(), NC_NOWRITE, &ncid), NC_NOERR);
  int var = -1;
  double height = 0;
  ASSERT_EQ(nc_inq_varid(ncid, "height_m", &var), NC_NOERR);
  ASSERT_EQ(nc_get_var_double(ncid, var, &height), NC_NOERR);
  EXPECT_EQ(height, 0.4);
  size_t n = 0;
  int obs = -1;
  ASSERT_EQ(nc_inq_dimid(ncid, "obs", &obs), NC_NOERR);
  nc_inq_dimlen(ncid, obs, &n);
  EXPECT_EQ(n, 800u);
  std::vector<float> heading(n);
  ASSERT_EQ(nc_inq_varid(ncid, "heading_deg", &var), NC_NOERR);
  ASSERT_EQ(nc_get_var_float(ncid, var, heading.data()), NC_NOERR);
  nc_close(ncid);
  for (float h : heading) EXPECT_NEAR(h, 0, 1e-4);
}

TEST(Targets, ARandomSurveyFindsEveryStrongTargetNearItsTruth) {
  const TempDir dir("targets");
  int expected = 0, found = 0, false_alarms = 0;
  std::vector<double> horizontal_ratio, depth_ratio, angle;
  double line_km = 0;
  for (uint64_t seed : {11, 12, 13}) {
    std::vector<Truth> truth;
    const int lines = 4;
    const double length = 40;
    const std::string toml = SurveyToml(seed, lines, length, &truth);
    const double seconds = (lines * length + (lines - 1) * 2) / 2.0;
    Found f;
    ASSERT_NO_FATAL_FAILURE(RunSurvey(dir, seed, toml, seconds, &f));
    line_km += lines * length / 1000;
    std::vector<bool> used(f.targets.size(), false);
    for (const Truth& t : truth) {
      expected += t.snr >= 10;
      int best = -1;
      double err = 1e9;
      for (size_t k = 0; k < f.targets.size(); ++k) {
        const double e = (Enu(f.targets[k]) - t.p).head<2>().norm();
        if (!used[k] && e < err) err = e, best = static_cast<int>(k);
      }
      if (best < 0 || err > 1.5) {
        EXPECT_LT(t.snr, 10) << "seed " << seed << ": the target at " << t.p.transpose()
                             << " (|m| " << t.m.norm() << ") was not found";
        continue;
      }
      used[best] = true;
      if (t.snr < 10) continue;  // found, and not a false alarm, but not held to figures
      ++found;
      const formats::TargetRecord& r = f.targets[best];
      const calib::Vec3 p = Enu(r);
      horizontal_ratio.push_back((p - t.p).head<2>().norm() /
                                 std::max(0.05, r.target.sigma_enu.head<2>().norm()));
      depth_ratio.push_back(std::abs(p.z() - t.p.z()) /
                            std::max(0.05, r.target.sigma_enu.z()));
      angle.push_back(
          std::acos(std::clamp(r.target.moment_enu.normalized().dot(t.m.normalized()),
                               -1.0, 1.0)) /
          calib::kDeg);
      EXPECT_GT(r.target.dipolarity, 0.8) << "a compact dipole is dipolar";
    }
    for (bool u : used) false_alarms += !u;
  }
  EXPECT_GE(found * 100, expected * 95) << found << " of " << expected;
  EXPECT_LE(false_alarms, std::max(1.0, line_km)) << "per " << line_km << " km of line";
  auto median = [](std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v.empty() ? 1e9 : v[v.size() / 2];
  };
  // Errors in units of the reported σ (itself the bound at the estimate).
  EXPECT_LE(median(horizontal_ratio), 1.5);
  EXPECT_LE(median(depth_ratio), 1.5);
  EXPECT_LE(median(angle), 10.0);
}

TEST(Targets, TheFileOpensInGdalAsPointFeaturesWithEveryProperty) {
  const TempDir dir("targets-gdal");
  std::vector<Truth> truth;
  Found f;
  ASSERT_NO_FATAL_FAILURE(RunSurvey(dir, 21, SurveyToml(21, 2, 30, &truth), 31, &f));
  ASSERT_FALSE(f.targets.empty());
  const auto r = testing::RunCommand("ogrinfo -ro -al -so '" + f.geojson + "'");
  ASSERT_EQ(r.code, 0) << r.all();
  EXPECT_NE(r.out.find("Geometry: Point"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("Feature Count: " + std::to_string(f.targets.size())),
            std::string::npos)
      << r.out;
  for (const char* p :
       {"id", "time", "depth_m", "moment_Am2", "sigma_east_m", "sigma_north_m",
        "sigma_depth_m", "snr", "dipolarity", "calibration"})
    EXPECT_NE(r.out.find(std::string(p) + ": "), std::string::npos) << p << "\n" << r.out;
  // The CSV has the same targets, with lat and lon.
  const auto csv = Tensorcal("targets --netcdf '" + f.nc + "' --format csv --out '" +
                             (dir.path() / "t.csv").string() + "'");
  ASSERT_EQ(csv.code, 0) << csv.all();
  std::ifstream in(dir.path() / "t.csv");
  std::string header;
  std::getline(in, header);
  EXPECT_EQ(header.rfind("id,time,lat,lon,depth_m,", 0), 0u) << header;
  size_t rows = 0;
  for (std::string line; std::getline(in, line);) rows += !line.empty();
  EXPECT_EQ(rows, f.targets.size());
}

TEST(Targets, BadInputNamesTheFileAndVariable) {
  const TempDir dir("targets-bad");
  // A NetCDF written without a calibration: the vectors are raw.
  std::vector<Truth> truth;
  std::ofstream(dir.path() / "s.toml") << SurveyToml(5, 1, 20, &truth);
  auto r = Tensorcal("record-sim --config '" + (dir.path() / "s.toml").string() +
                     "' --seconds 3 --out '" + (dir.path() / "c.tcap").string() + "'");
  ASSERT_EQ(r.code, 0) << r.all();
  const std::string raw = (dir.path() / "raw.nc").string();
  r = Tensorcal("replay --capture '" + (dir.path() / "c.tcap").string() +
                "' --format netcdf --out '" + raw + "'");
  ASSERT_EQ(r.code, 0) << r.all();
  r = Tensorcal("targets --netcdf '" + raw + "' --out '" +
                (dir.path() / "t.geojson").string() + "'");
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find(raw + ": attribute 'calibration'"), std::string::npos) << r.err;
  EXPECT_FALSE(std::filesystem::exists(dir.path() / "t.geojson"));
  // Not a NetCDF file at all.
  std::ofstream(dir.path() / "junk.nc") << "not netcdf";
  r = Tensorcal("targets --netcdf '" + (dir.path() / "junk.nc").string() +
                "' --out x.geojson");
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("junk.nc: cannot open as NetCDF"), std::string::npos) << r.err;
  // A [[sim.target]] with a typo is refused with its line.
  std::ofstream(dir.path() / "typo.toml")
      << "[gnss]\ndriver = \"sim\"\n[[sim.target]]\nlat = 52\nlon = 5\ndepth = 1\n"
         "moment_Am2 = [0, 0, 1]\n";
  r = Tensorcal("record-sim --config '" + (dir.path() / "typo.toml").string() +
                "' --seconds 1 --out '" + (dir.path() / "t.tcap").string() + "'");
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("typo.toml:6: sim.target[1].depth: unknown key"),
            std::string::npos)
      << r.err;
}

}  // namespace
}  // namespace tensorcal
