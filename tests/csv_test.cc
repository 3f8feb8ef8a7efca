// CSV as spreadsheets and pandas write it (docs/formats.md#posture-csv): BOM, quotes,
// CRLF, ';' and tab, through the tokenizer, the posture reader and `tensorcal calibrate`.
#include "formats/csv.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "formats/atomic_file.h"
#include "formats/posture_csv.h"
#include "sim/scenario.h"
#include "tests/cli_runner.h"
#include "tests/temp_dir.h"

namespace tensorcal::formats {
namespace {

using ::testing::ElementsAre;
using ::testing::HasSubstr;

const char* kHeader =
    "posture,time_s,tmi_nT,s1_x_nT,s1_y_nT,s1_z_nT,s2_x_nT,s2_y_nT,s2_z_nT,s3_x_nT,"
    "s3_y_nT,s3_z_nT,s4_x_nT,s4_y_nT,s4_z_nT";

// The text as a spreadsheet saves it as "CSV UTF-8": a BOM, every field quoted,
// CRLF, `sep` between fields, and `decimal` in place of '.'; comments dropped.
std::string AsSpreadsheet(const std::string& csv, char sep, char decimal = '.') {
  std::string out = "\xEF\xBB\xBF";
  std::istringstream in(csv);
  for (std::string line; std::getline(in, line);) {
    if (line.empty() || line[0] == '#') continue;
    std::string row = "\"";
    for (char c : line) {
      if (c == ',') {
        row += std::string("\"") + sep + "\"";
      } else {
        row += c == '.' ? decimal : c;
      }
    }
    out += row + "\"\r\n";
  }
  return out;
}

std::vector<std::vector<std::string>> Records(const std::string& text, char sep = ',') {
  CsvReader csv(text, "t.csv", {.separator = sep});
  std::vector<std::vector<std::string>> out;
  for (;;) {
    Result<bool> more = csv.Next();
    EXPECT_TRUE(more) << more.error();
    if (!more || !*more) break;
    out.emplace_back(csv.fields().begin(), csv.fields().end());
  }
  return out;
}

TEST(CsvReader, QuotedFieldsHoldSeparatorsQuotesAndLineBreaks) {
  const auto r =
      Records("a, \"b,c\" ,\"say \"\"hi\"\"\"\r\n# note\n\n\"two\nlines\",x,\n");
  ASSERT_EQ(r.size(), 2u);
  EXPECT_THAT(r[0], ElementsAre("a", "b,c", "say \"hi\""));
  EXPECT_THAT(r[1], ElementsAre("two\nlines", "x", ""));
  EXPECT_THAT(Records("a;\"1,5\";c", ';')[0], ElementsAre("a", "1,5", "c"));
  EXPECT_THAT(Records("a\t b \t\"c\"", '\t')[0], ElementsAre("a", "b", "c"));
}

TEST(CsvReader, LineNumbersCountBreaksInsideQuotes) {
  CsvReader csv("h\n\"a\nb\nc\"\nnext\n", "q.csv");
  ASSERT_TRUE(*csv.Next());
  ASSERT_TRUE(*csv.Next());
  EXPECT_EQ(csv.line(), 2);
  ASSERT_TRUE(*csv.Next());
  EXPECT_EQ(csv.line(), 5);
  EXPECT_EQ(csv.Where(1), "q.csv:5:1: ");
}

TEST(CsvReader, BadQuotingNamesFileLineAndField) {
  CsvReader open("a,b\nc,\"never closed\n\n", "o.csv");
  ASSERT_TRUE(*open.Next());
  Result<bool> r = open.Next();
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error(), "o.csv:2:2: a quoted field is never closed");
  CsvReader after("a,\"b\"x,c\n", "a.csv");
  r = after.Next();
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error(), "a.csv:1:2: text after the closing quote of a field");
}

TEST(CsvReader, SeparatorIsFoundFromTheFirstRecord) {
  EXPECT_EQ(DetectSeparator("# a;b;c;d\na,b;c\n"), ',');
  EXPECT_EQ(DetectSeparator("\xEF\xBB\xBF\"a,b\";c;d\n1,5;2;3"), ';');
  EXPECT_EQ(DetectSeparator("a\tb\tc\n"), '\t');
  EXPECT_EQ(DetectSeparator(""), ',');
}

class SpreadsheetTest : public ::testing::Test {
 protected:
  void SetUp() override {
    sim::Scenario s;
    s.plan = {{sim::PlanStep::Kind::kRandom, 'z', 0, 40, calib::Vec3::Zero()}};
    plain_ = FormatPostureCsv(sim::Simulate(s, 7).postures, "made by csv_test");
    const Result<PostureFile> f = ParsePostureCsv(plain_, "plain.csv");
    ASSERT_TRUE(f) << f.error();
    expected_ = f->postures;
  }
  void ExpectSame(const Result<PostureFile>& f) {
    ASSERT_TRUE(f) << f.error();
    EXPECT_TRUE(f->warnings.empty());
    ASSERT_EQ(f->postures.size(), expected_.size());
    for (size_t k = 0; k < expected_.size(); ++k) {
      EXPECT_EQ(f->postures[k].id, expected_[k].id);
      EXPECT_EQ(f->postures[k].tmi, expected_[k].tmi);
      for (int n = 0; n < 4; ++n) EXPECT_EQ(f->postures[k].raw[n], expected_[k].raw[n]);
      EXPECT_EQ(*f->postures[k].attitude, *expected_[k].attitude);
    }
  }
  std::string plain_;
  calib::PostureSet expected_;
};

TEST_F(SpreadsheetTest, BomQuotesAndCrlfReadAsThePlainFile) {
  ExpectSame(ParsePostureCsv(AsSpreadsheet(plain_, ','), "s.csv"));
}

TEST_F(SpreadsheetTest, SemicolonAndTabSeparatedFilesAreRead) {
  ExpectSame(ParsePostureCsv(AsSpreadsheet(plain_, ';'), "semi.csv"));
  ExpectSame(ParsePostureCsv(AsSpreadsheet(plain_, '\t'), "tab.tsv"));
}

TEST_F(SpreadsheetTest, ADecimalCommaIsRefusedWithAMessageThatSaysSo) {
  const Result<PostureFile> f =
      ParsePostureCsv(AsSpreadsheet(plain_, ';', ','), "europe.csv");
  ASSERT_FALSE(f);
  EXPECT_THAT(f.error(), HasSubstr("europe.csv:2:2: column 'time_s': '"));
  EXPECT_THAT(f.error(), HasSubstr("uses ',' as the decimal separator"));
}

TEST(PostureCsv, AHeaderReadWithTheWrongSeparatorSaysWhichWasFound) {
  const Result<PostureFile> f =
      ParsePostureCsv("posture;time_s;tmi_nT\n1;2;3\n", "s.csv");
  ASSERT_FALSE(f);
  EXPECT_EQ(f.error(),
            "s.csv:1: missing required column 's1_x_nT' (the header was read as "
            "';'-separated)");
}

TEST(PostureCsv, ErrorsAfterAMultiLineFieldNameTheRightLine) {
  const std::string text = std::string(kHeader) +
                           ",note\n1,0,55000,1,2,3,4,5,6,7,8,9,10,11,12,\"two\nlines\"\n"
                           "2,0,55000,1,2,3,4,5,6,7,8,x,10,11,12,ok\n";
  const Result<PostureFile> f = ParsePostureCsv(text, "m.csv");
  ASSERT_FALSE(f);
  EXPECT_EQ(f.error(), "m.csv:4:12: column 's3_z_nT': 'x' is not a number");
}

TEST(PostureCsv, HugePostureIdsAreRefusedNotWrapped) {
  const Result<PostureFile> f = ParsePostureCsv(
      std::string(kHeader) + "\n1e12,0,55000,1,2,3,4,5,6,7,8,9,10,11,12\n", "h.csv");
  ASSERT_FALSE(f);
  EXPECT_EQ(f.error(), "h.csv:2:1: column 'posture': '1e12' is out of range");
}

// The path a user takes: a spreadsheet's file calibrates exactly as the original.
TEST(SpreadsheetCli, CalibrateReadsASemicolonSpreadsheetAsTheOriginal) {
  testing::TempDir dir("csv");
  ASSERT_EQ(testing::Tensorcal("simulate --paper --out p.csv --seed 5", dir.path()).code,
            0);
  const Result<std::string> plain = ReadFile((dir.path() / "p.csv").string());
  ASSERT_TRUE(plain);
  ASSERT_TRUE(
      WriteFileAtomic((dir.path() / "s.csv").string(), AsSpreadsheet(*plain, ';')));
  for (const char* f : {"p", "s"}) {
    const testing::CommandResult r =
        testing::Tensorcal(std::string("calibrate --no-covariance --postures ") + f +
                               ".csv --out " + f + ".json",
                           dir.path());
    ASSERT_EQ(r.code, 0) << r.all();
  }
  auto sensors = [&](const char* f) {
    return nlohmann::json::parse(*ReadFile((dir.path() / f).string()))["sensors"];
  };
  EXPECT_EQ(sensors("p.json"), sensors("s.json"));
  EXPECT_NE(sensors("p.json")[0]["cx"].get<double>(), 1.0);  // a real fit, not defaults
}

// The mapped view is the file's bytes; what cannot be mapped is read instead, and a
// missing file is an error that names it (what `tensorcal calibrate` then prints).
TEST(MappedFile, GivesTheFilesBytesReadsWhatCannotBeMappedAndNamesAMissingFile) {
  testing::TempDir dir("mapped");
  const std::string text =
      "\xEF\xBB\xBF\"posture\";x\r\n1;2\r\n" + std::string(70000, 'z');
  const std::string path = (dir.path() / "p.csv").string();
  std::ofstream(path, std::ios::binary) << text;
  Result<MappedFile> f = MappedFile::Open(path);
  ASSERT_TRUE(f) << f.error();
  EXPECT_EQ(f->text(), text);
  MappedFile moved = std::move(*f);  // the view moves with it
  EXPECT_EQ(moved.text(), text);

  std::ofstream(dir.path() / "empty.csv");  // mmap refuses length 0
  Result<MappedFile> empty = MappedFile::Open((dir.path() / "empty.csv").string());
  ASSERT_TRUE(empty) << empty.error();
  EXPECT_EQ(empty->text(), "");

  Result<MappedFile> proc = MappedFile::Open("/proc/self/status");  // size 0 in stat
  ASSERT_TRUE(proc) << proc.error();
  EXPECT_THAT(std::string(proc->text()), HasSubstr("Name:"));

  Result<MappedFile> missing = MappedFile::Open((dir.path() / "nope.csv").string());
  ASSERT_FALSE(missing);
  EXPECT_THAT(missing.error(), HasSubstr("nope.csv: cannot open"));
}

}  // namespace
}  // namespace tensorcal::formats
