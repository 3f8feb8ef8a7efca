// The capture file: round trip, flushing, and what a power cut or a bad sector
// leaves behind.
#include "capture/capture.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <unistd.h>
#include <zlib.h>

#include <cstring>
#include <filesystem>
#include <fstream>
#include <thread>

#include "formats/atomic_file.h"
#include "tests/temp_dir.h"

namespace tensorcal::capture {
namespace {

using ::testing::HasSubstr;
namespace fs = std::filesystem;

class Capture : public ::testing::Test {
 protected:
  // A capture with one record of each kind; returns the path.
  std::string MakeCapture(int adc_blocks = 3) {
    const std::string path = (dir_ / "a.tcap").string();
    auto w = CaptureWriter::Create(path, R"({"rig":"test"})");
    EXPECT_TRUE(w) << w.error();
    for (int k = 0; k < adc_blocks; ++k) {
      drivers::adc::AdcBlock b;
      b.channels = 12;
      b.first_frame = 10u * k;
      for (int i = 0; i < 120; ++i)
        b.codes.push_back(static_cast<uint16_t>(1000 * k + i));
      b.at = {1000 + k, 2000 + k};
      b.gap_before = k == 1;
      if (b.gap_before) b.gap_reason = "FIFO overrun";
      (*w)->Add(AdcRecord(b));
    }
    (*w)->Add(TmiLineRecord({5, 6}, "115014.0  48484.12 99"));
    (*w)->Add(PlatformRecord({7, 8}, {30.5, -20.25, 90, 2, 0}));
    (*w)->Add(EventRecord({9, 10}, R"({"event":"posture","n":1})"));
    EXPECT_TRUE((*w)->Flush());
    return path;
  }

  testing::TempDir tmp_{"capture"};
  const fs::path& dir_ = tmp_.path();
};

TEST_F(Capture, EveryRecordKindRoundTrips) {
  auto r = CaptureReader::Open(MakeCapture());
  ASSERT_TRUE(r) << r.error();
  EXPECT_EQ((*r)->header_json(), R"({"rig":"test"})");
  std::vector<Record> recs;
  while (auto rec = (*r)->Next()) recs.push_back(*rec);
  ASSERT_EQ(recs.size(), 6u);
  EXPECT_TRUE((*r)->warnings().empty());
  EXPECT_EQ(recs[1].adc.first_frame, 10u);
  EXPECT_TRUE(recs[1].adc.gap_before);
  EXPECT_EQ(recs[1].adc.gap_reason, "FIFO overrun");
  EXPECT_EQ(recs[2].adc.codes.size(), 120u);
  EXPECT_EQ(recs[2].adc.codes[7], 2007);
  EXPECT_EQ(recs[2].at.mono_ns, 1002);
  EXPECT_EQ(recs[2].at.utc_ns, 2002);
  EXPECT_EQ(recs[3].type, RecordType::kTmiLine);
  EXPECT_EQ(recs[3].text, "115014.0  48484.12 99");
  EXPECT_EQ(recs[4].platform.pitch_deg, -20.25);
  EXPECT_EQ(recs[4].platform.status, 2);
  EXPECT_EQ(recs[5].text, R"({"event":"posture","n":1})");
}

// The kinds that record whatever the devices said (docs/capture-format.md).
TEST_F(Capture, ReadingsRejectionsAndCommandsRoundTrip) {
  const std::string path = (dir_ / "b.tcap").string();
  auto w = CaptureWriter::Create(path, "{}");
  ASSERT_TRUE(w) << w.error();
  (*w)->Add(TmiReadingRecord({1, 2}, {54321.25, 95, std::nullopt}));
  (*w)->Add(TmiReadingRecord({3, 4}, {48000.5, -1, 43200.25}));
  (*w)->Add(TmiRejectedRecord({5, 6}, "registers 10-11: 0x7fc0 0x0000",
                              "field is not a finite number"));
  (*w)->Add(
      PlatformCommandRecord({7, 8}, {PlatformCommand::Kind::kMove, 30, -20.5, 90, ""}));
  (*w)->Add(
      PlatformCommandRecord({9, 10}, {PlatformCommand::Kind::kHome, 0, 0, 0, "timeout"}));
  ASSERT_TRUE((*w)->Flush());
  auto r = CaptureReader::Open(path);
  ASSERT_TRUE(r) << r.error();
  std::vector<Record> recs;
  while (auto rec = (*r)->Next()) recs.push_back(*rec);
  ASSERT_EQ(recs.size(), 5u);
  EXPECT_TRUE((*r)->warnings().empty());
  EXPECT_EQ(recs[0].type, RecordType::kTmiReading);
  EXPECT_EQ(recs[0].tmi.field_nT, 54321.25);
  EXPECT_EQ(recs[0].tmi.quality, 95);
  EXPECT_FALSE(recs[0].tmi.device_time);
  EXPECT_EQ(recs[1].tmi.quality, -1);
  EXPECT_EQ(recs[1].tmi.device_time, 43200.25);
  EXPECT_EQ(recs[2].type, RecordType::kTmiRejected);
  EXPECT_EQ(recs[2].text, "registers 10-11: 0x7fc0 0x0000");
  EXPECT_EQ(recs[2].why, "field is not a finite number");
  EXPECT_EQ(recs[2].at.utc_ns, 6);
  EXPECT_EQ(recs[3].type, RecordType::kPlatformCommand);
  EXPECT_EQ(recs[3].command.kind, PlatformCommand::Kind::kMove);
  EXPECT_EQ(recs[3].command.pitch_deg, -20.5);
  EXPECT_EQ(recs[3].command.error, "");
  EXPECT_EQ(recs[4].command.kind, PlatformCommand::Kind::kHome);
  EXPECT_EQ(recs[4].command.error, "timeout");
}

// A later version of a kind may append fields: a reader of version 1 reads
// the fields it knows. A version 0 or a short payload is damage, skipped.
TEST_F(Capture, ALaterPayloadVersionIsReadAndADamagedOneSkipped) {
  Record r;
  r.type = RecordType::kTmiReading;
  r.tmi = {50000, 90, std::nullopt};
  std::string rec = EncodeRecord(r);
  // Rebuild it as version 2 with 4 more bytes: payload and CRC change.
  const size_t head = 4 + 1 + 1 + 4 + 8 + 8;
  std::string payload = rec.substr(head, rec.size() - head - 4);
  payload[0] = 2;
  payload += "more";
  std::string v2 = rec.substr(0, head) + payload;
  const uint32_t len = static_cast<uint32_t>(payload.size());
  std::memcpy(&v2[6], &len, 4);
  const uint32_t crc = static_cast<uint32_t>(
      crc32(0, reinterpret_cast<const Bytef*>(v2.data() + 4), v2.size() - 4));
  v2.append(reinterpret_cast<const char*>(&crc), 4);
  size_t used = 0;
  std::string why;
  std::optional<Record> got = DecodeRecord(v2, &used, &why);
  ASSERT_TRUE(got) << why;
  EXPECT_EQ(used, v2.size());
  EXPECT_EQ(got->tmi.field_nT, 50000);
  EXPECT_EQ(got->tmi.quality, 90);
  // Version 0 does not exist: the record is skipped whole, with why.
  std::string v0 = rec;
  v0[head] = 0;
  const uint32_t crc0 = static_cast<uint32_t>(
      crc32(0, reinterpret_cast<const Bytef*>(v0.data() + 4), v0.size() - 4 - 4));
  std::memcpy(&v0[v0.size() - 4], &crc0, 4);
  EXPECT_FALSE(DecodeRecord(v0, &used, &why));
  EXPECT_EQ(used, v0.size());
  EXPECT_EQ(why, "malformed record of type 5");
}

TEST_F(Capture, AWriterFlushesToDiskAtLeastOnceASecondWithoutClosing) {
  const std::string path = (dir_ / "live.tcap").string();
  auto w = CaptureWriter::Create(path, "{}", 0.2);
  ASSERT_TRUE(w);
  const auto size0 = fs::file_size(path);
  (*w)->Add(TmiLineRecord({1, 1}, "115014.0  48484.12 99"));
  ASSERT_TRUE((*w)->MaybeFlush());
  EXPECT_EQ(fs::file_size(path), size0);  // not yet: less than flush_s ago
  std::this_thread::sleep_for(std::chrono::milliseconds(250));
  ASSERT_TRUE((*w)->MaybeFlush());
  EXPECT_GT(fs::file_size(path), size0);  // on disk while the writer is still open
  auto r = CaptureReader::Open(path);
  ASSERT_TRUE(r);
  EXPECT_TRUE((*r)->Next());
}

TEST_F(Capture, ACorruptRecordIsSkippedWithAWarningAndTheRestRead) {
  const std::string path = MakeCapture();
  std::string bytes = *formats::ReadFile(path);
  auto r0 = CaptureReader::FromBytes(bytes, "x");
  (*r0)->Next();
  const uint64_t second = (*r0)->Next()->offset;
  bytes[second + 40] ^= 0x5a;  // a flipped byte inside the second ADC block
  auto r = CaptureReader::FromBytes(bytes, "bad.tcap");
  ASSERT_TRUE(r);
  std::vector<Record> recs;
  while (auto rec = (*r)->Next()) recs.push_back(*rec);
  EXPECT_EQ(recs.size(), 5u);
  ASSERT_EQ((*r)->warnings().size(), 1u);
  EXPECT_THAT((*r)->warnings()[0], HasSubstr("bad.tcap: "));
  EXPECT_THAT((*r)->warnings()[0], HasSubstr("at offset " + std::to_string(second) +
                                             " skipped (CRC mismatch)"));
  EXPECT_EQ(recs[1].adc.first_frame, 20u);  // the record after the bad one
  EXPECT_EQ(recs[2].type, RecordType::kTmiLine);
}

TEST_F(Capture, ATruncatedTailStopsCleanlyAfterTheLastWholeRecord) {
  const std::string path = MakeCapture();
  const std::string bytes = *formats::ReadFile(path);
  for (size_t cut : {bytes.size() - 1, bytes.size() - 20, bytes.size() - 40}) {
    auto r = CaptureReader::FromBytes(bytes.substr(0, cut), "cut.tcap");
    ASSERT_TRUE(r);
    int n = 0;
    while ((*r)->Next()) ++n;
    EXPECT_EQ(n, 5) << "cut at " << cut;
    ASSERT_EQ((*r)->warnings().size(), 1u);
    EXPECT_THAT((*r)->warnings()[0], HasSubstr("are a truncated record; stopping there"));
  }
}

TEST_F(Capture, BadFilesAreNamedAndAnExistingCaptureIsNeverOverwritten) {
  const std::string path = MakeCapture();
  auto w = CaptureWriter::Create(path, "{}");
  ASSERT_FALSE(w);
  EXPECT_THAT(w.error(), HasSubstr(path + ": cannot create the capture: File exists"));
  EXPECT_THAT(CaptureReader::FromBytes("hello world, not a capture", "x.bin").error(),
              HasSubstr("x.bin: not a tensorcal capture"));
  std::string bytes = *formats::ReadFile(path);
  bytes[4] = 9;  // version 9
  EXPECT_THAT(CaptureReader::FromBytes(bytes, "v.tcap").error(),
              HasSubstr("capture version 9 is not supported"));
  bytes = *formats::ReadFile(path);
  bytes[12] ^= 1;  // inside the header JSON
  EXPECT_THAT(CaptureReader::FromBytes(bytes, "h.tcap").error(),
              HasSubstr("the header is corrupt"));
  EXPECT_THAT(CaptureReader::Open((dir_ / "none.tcap").string()).error(),
              HasSubstr("cannot open"));
}

}  // namespace
}  // namespace tensorcal::capture
