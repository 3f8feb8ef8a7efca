// Replay regression: the committed capture of the simulated rig, replayed, gives
// the committed output byte for byte; damage is survived; the replay backends
// play the same records back.
#include "capture/replay.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <tuple>
#include <vector>

#include "formats/atomic_file.h"
#include "formats/calibration_json.h"
#include "tests/cli_runner.h"
#include "tests/temp_dir.h"

namespace tensorcal::capture {
namespace {

using ::testing::HasSubstr;
namespace fs = std::filesystem;

const std::string kData = TENSORCAL_TEST_DATA;

using testing::Tensorcal;

class Replay : public ::testing::Test {
 protected:
  testing::TempDir tmp_{"replay"};
  const fs::path& dir_ = tmp_.path();
};

TEST_F(Replay, TheCommittedCaptureGivesTheCommittedOutput) {
  const auto r = Tensorcal("replay --capture " + kData + "/sim-rig.tcap --calibration " +
                               kData + "/sim-rig.calibration.json --decimate 10",
                           dir_);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(r.out, *formats::ReadFile(kData + "/sim-rig.expected.ndjson"));
  EXPECT_THAT(r.err, HasSubstr("18 ADC blocks (175 frames, 1 gaps) → 17 tensors"));
}

TEST_F(Replay, InRealTimeTheSameOutputTakesAsLongAsTheCapture) {
  const auto t0 = std::chrono::steady_clock::now();
  const auto r =
      Tensorcal("replay --real-time --capture " + kData + "/sim-rig.tcap --calibration " +
                    kData + "/sim-rig.calibration.json --decimate 10",
                dir_);
  const double took =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(r.out, *formats::ReadFile(kData + "/sim-rig.expected.ndjson"));
  EXPECT_GT(took, 0.95);
  EXPECT_LT(took, 2.0);
}

TEST_F(Replay, TheExpectedOutputIsPhysicallyRight) {
  std::istringstream in(*formats::ReadFile(kData + "/sim-rig.expected.ndjson"));
  int tensors = 0, gaps = 0, tmi = 0;
  for (std::string line; std::getline(in, line);) {
    const nlohmann::json j = nlohmann::json::parse(line);
    if (j["class"] == "TENSOR") {
      ++tensors;
      EXPECT_NEAR(j["tmi"].get<double>(), 55000, 5);  // the calibrated centre field
      for (const char* c : {"Bxx", "Bxy", "Bxz", "Byx", "Byy", "Byz"}) {
        EXPECT_LT(std::abs(j[c].get<double>()), 20) << c;  // a uniform field: noise only
      }
      if (j.value("gap", false)) {
        ++gaps;
        EXPECT_EQ(j["gap_reason"], "FIFO overrun");
      }
    } else if (j["class"] == "TMI") {
      ++tmi;
      EXPECT_NEAR(j["field"].get<double>(), 55000, 0.1);
    }
  }
  EXPECT_EQ(tensors, 17);
  EXPECT_EQ(gaps, 1);
  EXPECT_EQ(tmi, 3);
}

TEST_F(Replay, RecordSimIsDeterministic) {
  const auto r = Tensorcal(
      "record-sim --seconds 1 --rate 200 --seed 7 --gap-at 100 --out again.tcap", dir_);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_EQ(*formats::ReadFile((dir_ / "again.tcap").string()),
            *formats::ReadFile(kData + "/sim-rig.tcap"));
}

TEST_F(Replay, ADamagedCaptureIsReplayedAroundTheDamage) {
  std::string bytes = *formats::ReadFile(kData + "/sim-rig.tcap");
  bytes[bytes.size() / 2] ^= 0x55;
  bytes.resize(bytes.size() - 30);  // and a torn tail
  std::ofstream(dir_ / "bad.tcap", std::ios::binary) << bytes;
  const auto r = Tensorcal("replay --capture bad.tcap", dir_);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_THAT(r.err, HasSubstr("warning: bad.tcap: "));
  EXPECT_THAT(r.err, HasSubstr("skipped (CRC mismatch)"));
  EXPECT_THAT(r.err, HasSubstr("are a truncated record; stopping there"));
  std::istringstream out(r.out);
  int lines = 0;
  for (std::string l; std::getline(out, l); ++lines) {
    EXPECT_TRUE(nlohmann::json::accept(l)) << l;  // every line is whole, valid JSON
  }
  EXPECT_GT(lines, 150);
}

// An ADC record skipped as corrupt is a hole in the data, and
// the replay says so on the next TENSOR line, as the daemon does for its drops.
TEST_F(Replay, ASkippedAdcRecordIsMarkedAsAGap) {
  std::string bytes = *formats::ReadFile(kData + "/sim-rig.tcap");
  auto reader = CaptureReader::FromBytes(bytes, "sim-rig.tcap");
  ASSERT_TRUE(reader) << reader.error();
  std::vector<Record> adc;
  while (auto r = (*reader)->Next())
    if (r->type == RecordType::kAdcBlock) adc.push_back(*r);
  ASSERT_GT(adc.size(), 10u);
  const Record& victim = adc[adc.size() / 4];  // well before the recorded overrun
  ASSERT_FALSE(victim.adc.gap_before);
  bytes[victim.offset + 40] ^= 0x55;  // inside its payload: a CRC mismatch
  std::ofstream(dir_ / "hole.tcap", std::ios::binary) << bytes;
  const auto r = Tensorcal("replay --capture hole.tcap", dir_);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_THAT(r.err, HasSubstr("skipped (CRC mismatch)"));
  std::istringstream out(r.out);
  int holes = 0;
  for (std::string l; std::getline(out, l);) {
    const nlohmann::json j = nlohmann::json::parse(l);
    if (j.value("gap", false) && j["gap_reason"].get<std::string>().find(
                                     "corrupt records skipped") != std::string::npos) {
      ++holes;
      EXPECT_THAT(j["gap_reason"].get<std::string>(),
                  HasSubstr(std::to_string(victim.adc.frames()) + " frames missing"));
    }
  }
  EXPECT_EQ(holes, 1);
  EXPECT_THAT(r.err, HasSubstr("2 gaps"));  // the recorded overrun and the hole
}

// A capture the daemon rotated, given in order, replays as the one stream it was:
// the same clock, averaging and gap detection as the unrotated file. Cut between
// two ADC blocks where a TENSOR average is half full, so a replay that restarted
// its state per file would differ.
TEST_F(Replay, RotatedFilesGivenInOrderReplayAsOneCapture) {
  auto reader = CaptureReader::Open(kData + "/sim-rig.tcap");
  ASSERT_TRUE(reader) << reader.error();
  const std::string header = (*reader)->header_json();
  std::vector<Record> all;
  while (auto r = (*reader)->Next()) all.push_back(*r);
  size_t cut = all.size() / 2;
  while (cut < all.size() && all[cut].type != RecordType::kAdcBlock) ++cut;
  ASSERT_LT(cut, all.size());
  for (const auto& [name, from, to] :
       {std::tuple{"a.tcap", size_t{0}, cut}, std::tuple{"b.tcap", cut, all.size()}}) {
    auto w = CaptureWriter::Create((dir_ / name).string(), header);
    ASSERT_TRUE(w) << w.error();
    for (size_t i = from; i < to; ++i) (*w)->Add(all[i]);
    ASSERT_TRUE((*w)->Flush());
  }
  const std::string opts =
      " --calibration " + kData + "/sim-rig.calibration.json --decimate 10";
  const auto both = Tensorcal("replay --capture a.tcap --capture b.tcap" + opts, dir_);
  ASSERT_EQ(both.code, 0) << both.err;
  EXPECT_EQ(both.out, *formats::ReadFile(kData + "/sim-rig.expected.ndjson"));
  EXPECT_THAT(both.err, HasSubstr("a.tcap, b.tcap: 18 ADC blocks (175 frames, 1 gaps)"));
  // Alone, the second file starts its own clock and its own averages.
  const auto second = Tensorcal("replay --capture b.tcap" + opts, dir_);
  ASSERT_EQ(second.code, 0) << second.err;
  EXPECT_EQ(both.out.find(second.out), std::string::npos);

  // Files out of order leave a hole, which is a gap, never a silent splice...
  const auto swapped = Tensorcal("replay --capture b.tcap --capture a.tcap" + opts, dir_);
  ASSERT_EQ(swapped.code, 0) << swapped.err;
  EXPECT_THAT(swapped.err, HasSubstr("2 gaps"));
  // ...and a file of another rig is refused, naming both.
  std::string other = header;
  const size_t at = other.find("\"baseline_m\"");
  ASSERT_NE(at, std::string::npos);
  other.replace(at, std::string("\"baseline_m\"").size(), "\"baseline_m\":0.75,\"x\"");
  auto w = CaptureWriter::Create((dir_ / "c.tcap").string(), other);
  ASSERT_TRUE(w) << w.error();
  (*w)->Add(all[cut]);
  ASSERT_TRUE((*w)->Flush());
  const auto mixed = Tensorcal("replay --capture a.tcap --capture c.tcap" + opts, dir_);
  EXPECT_EQ(mixed.code, 1);
  EXPECT_THAT(mixed.err, HasSubstr("c.tcap: its rig"));
  EXPECT_THAT(mixed.err, HasSubstr("is not that of a.tcap"));
}

TEST_F(Replay, AMissingOrForeignFileIsAnError) {
  auto r = Tensorcal("replay --capture none.tcap", dir_);
  EXPECT_EQ(r.code, 1);
  EXPECT_THAT(r.err, HasSubstr("none.tcap: cannot open"));
  std::ofstream(dir_ / "x.tcap") << "not a capture at all";
  r = Tensorcal("replay --capture x.tcap", dir_);
  EXPECT_EQ(r.code, 1);
  EXPECT_THAT(r.err, HasSubstr("x.tcap: not a tensorcal capture"));
}

TEST_F(Replay, TheReplayBackendsPlayTheSameRecordsBack) {
  auto rec = Recording::Load(kData + "/sim-rig.tcap");
  ASSERT_TRUE(rec) << rec.error();
  EXPECT_EQ((*rec)->rig().rate_hz, 200u);
  EXPECT_EQ((*rec)->rig().last_channel, 11);
  auto adc = MakeReplayAdc(*rec, false);
  std::vector<drivers::adc::AdcBlock> blocks;
  for (int k = 0; k < 3; ++k) ASSERT_TRUE(adc->Poll(1, &blocks, nullptr));
  ASSERT_EQ(blocks.size(), 18u);
  EXPECT_EQ(adc->counters().frames, 175u);
  EXPECT_TRUE(std::any_of(blocks.begin(), blocks.end(),
                          [](const auto& b) { return b.gap_before; }));
  auto tmi = MakeReplayTmi(*rec, false, {});
  std::vector<drivers::tmi::TmiReading> readings;
  ASSERT_TRUE(tmi->Poll(1, &readings));
  ASSERT_EQ(readings.size(), 3u);
  EXPECT_NEAR(readings[0].field_nT, 55000, 0.1);
  auto plat = MakeReplayPlatform(*rec);
  auto st = plat->Read();
  ASSERT_TRUE(st);
  EXPECT_TRUE(st->moving);
  // In real time, one second of capture takes about one second.
  auto rt = MakeReplayAdc(*rec, true);
  std::vector<drivers::adc::AdcBlock> paced;
  const auto t0 = std::chrono::steady_clock::now();
  while (paced.size() < 18) ASSERT_TRUE(rt->Poll(20, &paced, nullptr));
  const double took =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_GT(took, 0.9);
  EXPECT_LT(took, 1.5);
}

}  // namespace
}  // namespace tensorcal::capture
