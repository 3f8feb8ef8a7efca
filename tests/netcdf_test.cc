// The NetCDF-CF survey output: the writer with frames built in-process (a
// position, a temperature, a gap) and tensorcald's [netcdf] sink killed with
// SIGKILL; each file is read back by Python's netCDF4 (tests/netcdf/dump_survey.py).
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <signal.h>

#include <chrono>
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <thread>

#include "formats/atomic_file.h"
#include "rig/netcdf_writer.h"
#include "rig/survey_track.h"
#include "tests/cli_runner.h"
#include "tests/daemon_runner.h"
#include "tests/temp_dir.h"

namespace tensorcal {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

// The file as Python's netCDF4 reads it.
nlohmann::json Dump(const fs::path& file) {
  const auto r = testing::RunCommand("'" TENSORCAL_PYTHON "' '" TENSORCAL_SOURCE_DIR
                                     "/tests/netcdf/dump_survey.py' '" +
                                     file.string() + "'");
  EXPECT_EQ(r.code, 0) << r.err;
  return nlohmann::json::parse(r.out, nullptr, false);
}

// Frame k of a line along a meridian: 1e-5° a frame, fixes 3, 2, 0 in turn.
rig::TensorFrame Frame(int k) {
  rig::TensorFrame f;
  f.seq = static_cast<uint64_t>(k);
  f.utc_ns = 1797120000LL * 1'000'000'000 + k * 1'000'000LL + 7;  // 1 kHz
  f.tensor.centre = calib::Vec3(100.0 + k, -200.5, 48000.25);
  f.tensor.tmi = 48000.0 + 0.125 * k;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) f.tensor.g(i, j) = 10.0 * i + j + 0.5 * k;
  f.calibration = rig::CalibrationId::Of("2026-12-13T00:00:00Z");
  f.gap_before = k == 3;
  if (k % 2 == 0) f.temp_C = 20.0 + k;
  f.temp_out_of_range = k == 5;
  if (k != 4) {
    const int fixes[] = {3, 2, 0};
    f.position = rig::FramePosition{.lat_deg = 45.0 + 1e-5 * k,
                                    .lon_deg = 7.25,
                                    .alt_m = 300.5,
                                    .fix = fixes[k % 3],
                                    .age_s = 0.25,
                                    .stale = k == 6};
  }
  return f;
}

TEST(NetcdfWriter, FramesAsTheyAreReadBackByNetCDF4WithFillValuesAndFlags) {
  testing::TempDir tmp("netcdf");
  rig::NetcdfOptions o;
  o.calibration_json = R"({"format":"tensorcal-calibration/1"})";
  o.calibration_id = "2026-12-13T00:00:00Z";
  o.rig_json = R"({"baseline_m":0.5})";
  o.chunk_frames = 4;  // several chunks, one partial
  std::vector<rig::TensorFrame> frames;
  for (int k = 0; k < 10; ++k) frames.push_back(Frame(k));
  auto w = rig::NetcdfWriter::Create((tmp.path() / "s.nc").string(), o);
  ASSERT_TRUE(w) << w.error();
  ASSERT_TRUE((*w)->Append(frames));
  EXPECT_EQ((*w)->frames(), 10u);
  ASSERT_TRUE((*w)->Close());
  const nlohmann::json d = Dump(tmp.path() / "s.nc");
  ASSERT_TRUE(d.is_object());
  const auto& v = d["vars"];
  ASSERT_EQ(v["seq"].size(), 10u);
  for (int k = 0; k < 10; ++k) {
    const rig::TensorFrame& f = frames[static_cast<size_t>(k)];
    SCOPED_TRACE(k);
    EXPECT_NEAR(v["time"][k].get<double>(), 1797120000.0 + k * 1e-3, 1e-6);
    EXPECT_EQ(v["b_x"][k], 100.0 + k);
    EXPECT_EQ(v["tmi"][k], f.tensor.tmi);
    EXPECT_EQ(v["Bzy"][k], static_cast<float>(f.tensor.g(2, 1)));
    const bool fix = f.position && f.position->fix >= 2;
    EXPECT_EQ(v["fix"][k], f.position ? f.position->fix : 0);
    if (fix) {
      EXPECT_EQ(v["lat"][k], 45.0 + 1e-5 * k);  // a double: every digit
      EXPECT_EQ(v["alt"][k], 300.5);
    } else {
      EXPECT_TRUE(v["lat"][k].is_null() && v["lon"][k].is_null() &&
                  v["alt"][k].is_null());
    }
    EXPECT_EQ(v["temperature"][k].is_null(), !f.temp_C);
    const int want =
        (k == 3 ? 1 : 0) | (fix ? 0 : 2) | (k == 5 ? 4 : 0) | (k == 6 ? 8 : 0);
    EXPECT_EQ(v["flags"][k], want);
    EXPECT_EQ(v["calibration"][k], "2026-12-13T00:00:00Z");
  }
  EXPECT_EQ(d["attrs"]["featureType"], "trajectory");
  EXPECT_EQ(d["attrs"]["rig"], o.rig_json);
  EXPECT_EQ(d["var_attrs"]["flags"]["flag_masks"], "[1 2 4 8]");
}

TEST(NetcdfWriter, AFileThatCannotBeCreatedIsAnErrorNamingIt) {
  auto w = rig::NetcdfWriter::Create("/nonexistent-dir/s.nc", {});
  ASSERT_FALSE(w);
  EXPECT_THAT(w.error(), HasSubstr("/nonexistent-dir/s.nc: cannot create"));
  rig::NetcdfOptions bad;
  bad.chunk_frames = 0;
  EXPECT_THAT(rig::NetcdfWriter::Create("/tmp/x.nc", bad).error(),
              HasSubstr("chunk_frames"));
}

// A small survey: 4 lines of 50 frames, 1e-4° apart, the gradient growing east;
// `tensorcal survey-map` draws it, and refuses a file without positions.
TEST(SurveyMap, DrawsThePositionedFramesOfAFileAndRefusesOneWithoutPositions) {
  testing::TempDir tmp("survey-map");
  rig::NetcdfOptions o;
  o.calibration_id = "c";
  std::vector<rig::TensorFrame> frames;
  for (int line = 0; line < 4; ++line) {
    for (int k = 0; k < 50; ++k) {
      rig::TensorFrame f = Frame(static_cast<int>(frames.size()));
      f.position = rig::FramePosition{
          .lat_deg = 45 + 1e-4 * line, .lon_deg = 7 + 2e-5 * k, .alt_m = 300, .fix = 3};
      f.tensor.g = calib::Mat3::Zero();
      f.tensor.g(0, 0) = k;
      f.tensor.g(1, 1) = -k;
      frames.push_back(f);
    }
  }
  frames[7].position->fix = 0;  // a frame without a fix is left off the map
  auto w = rig::NetcdfWriter::Create((tmp.path() / "s.nc").string(), o);
  ASSERT_TRUE(w && (*w)->Append(frames) && (*w)->Close());
  const auto r = testing::Tensorcal("survey-map --netcdf s.nc --out map.png", tmp.path());
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_THAT(r.err, HasSubstr("199 of 200 frames mapped"));
  auto png = formats::ReadFile((tmp.path() / "map.png").string());
  ASSERT_TRUE(png);
  EXPECT_EQ(png->substr(1, 3), "PNG");
  EXPECT_GT(png->size(), 5000u);
  EXPECT_DOUBLE_EQ(
      rig::TensorInvariant(std::array<double, 9>{3, 0, 0, 0, -3, 0, 0, 0, 0}.data()),
      3.0);  // sqrt(-(3*-3)) = ‖G‖_F/√2

  auto w2 = rig::NetcdfWriter::Create((tmp.path() / "none.nc").string(), o);
  ASSERT_TRUE(w2 && (*w2)->Append(std::vector<rig::TensorFrame>{Frame(4)}) &&
              (*w2)->Close());
  const auto none =
      testing::Tensorcal("survey-map --netcdf none.nc --out n.png", tmp.path());
  EXPECT_EQ(none.code, 1);
  EXPECT_THAT(none.err, HasSubstr("none.nc: none of its 1 frames has a position"));
  const auto bad =
      testing::Tensorcal("survey-map --netcdf rig.toml --out n.png", tmp.path());
  EXPECT_EQ(bad.code, 1);
  EXPECT_THAT(bad.err, HasSubstr("rig.toml: cannot open as NetCDF"));
}

// A power cut: tensorcald with [netcdf] is killed; the survey file opens and
// holds every frame up to the last flush, as the stream sent them.
TEST(NetcdfDaemon, KilledBySigkillTheFileHoldsTheFramesUpToTheLastFlush) {
  testing::TempDir tmp("netcdf-daemon");
  const fs::path state = tmp.path() / "state";
  std::ofstream(tmp.path() / "rig.toml")
      << "[daemon]\nstate_dir = \"" << state.string() << "\"\n"
      << "[adc]\ndriver = \"sim\"\nrate_hz = 1000\n"
      << "[platform]\ndriver = \"sim\"\nendpoint = \"tcp://127.0.0.1:0\"\n"
      << "[tmi]\ndriver = \"sim\"\n"
      << "[stream]\nlisten = \"127.0.0.1:0\"\noutput_rate_hz = 100\n"
      << "[netcdf]\nenabled = true\nflush_s = 0.5\n";
  testing::Daemon d(tmp.path() / "rig.toml", tmp.path() / "log.txt");
  const int port = d.Port();
  ASSERT_GT(port, 0) << d.Log();
  testing::StreamClient s(port);
  std::map<uint64_t, double> tmi;  // seq -> the stream's tmi
  for (int k = 0; k < 150; ++k) {
    const nlohmann::json j = s.Next("TENSOR");
    ASSERT_FALSE(j.is_null()) << d.Log();
    tmi[j["seq"]] = j["tmi"];
  }
  // Every frame streamed so far is flushed within flush_s and the sink's 0.1 s
  // tick; 2 s is that with a margin for a loaded machine.
  std::this_thread::sleep_for(std::chrono::seconds(2));
  d.Signal(SIGKILL);
  d.Wait(5);
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(state / "survey"))
    files.push_back(e.path());
  ASSERT_EQ(files.size(), 1u) << d.Log();
  EXPECT_EQ(files[0].extension(), ".nc");
  const nlohmann::json dump = Dump(files[0]);
  ASSERT_TRUE(dump.is_object()) << "the killed daemon's file does not open";
  const auto& seq = dump["vars"]["seq"];
  ASSERT_GE(seq.size(), tmi.size());
  for (size_t k = 0; k < seq.size(); ++k) ASSERT_EQ(seq[k], seq[0].get<uint64_t>() + k);
  for (const auto& [n, t] : tmi) {
    const size_t k = n - seq[0].get<uint64_t>();
    ASSERT_LT(k, seq.size()) << "frame " << n << " was streamed but not flushed";
    EXPECT_NEAR(dump["vars"]["tmi"][k].get<double>(), t, 0.5e-4 + 1e-9);
  }
  EXPECT_THAT(dump["attrs"]["config"].get<std::string>(), HasSubstr("[netcdf]"));
  EXPECT_THAT(dump["attrs"]["rig"].get<std::string>(), HasSubstr("baseline"));
  EXPECT_EQ(dump["attrs"]["Conventions"], "CF-1.8");
}

}  // namespace
}  // namespace tensorcal
