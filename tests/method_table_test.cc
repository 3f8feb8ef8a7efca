// The method table with the example row of docs/extending.md linked in: the new
// method is found by its name, calibrates, and its calibration file names it.
#include "calib/method_table.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>

#include "calib/calibrate.h"
#include "formats/calibration_json.h"
#include "sim/scenario.h"

namespace tensorcal::calib {
namespace {

using ::testing::HasSubstr;

TEST(MethodTable, ARegisteredRowIsAMethodByItsName) {
  const std::optional<Method> m = ParseMethod("every-posture");
  ASSERT_TRUE(m);
  EXPECT_EQ(MethodName(*m), "every-posture");
  EXPECT_EQ(MinPostures(*m), 10);
  EXPECT_THAT(MethodNames(" | "), HasSubstr("| every-posture"));
  EXPECT_EQ(AllMethods().back(), *m);
  EXPECT_EQ(RowOf(*m).fits,
            "the artificial method on every posture, without the outlier search");
}

// The example keeps the posture the artificial method excludes, and otherwise
// fits as that method does with --no-robust; its file says which method it was.
TEST(MethodTable, TheExampleMethodCalibratesAndItsFileNamesIt) {
  sim::Scenario s;
  s.outlier_fraction = 0.05;
  const sim::SimulatedSet set = sim::Simulate(s, 4);
  ASSERT_FALSE(set.outliers.empty());
  CalibrationOptions opt;
  opt.method = *ParseMethod("every-posture");
  opt.covariance = false;
  const Result<Calibration> mine = Calibrate(set.postures, opt);
  ASSERT_TRUE(mine) << mine.error();
  EXPECT_TRUE(mine->outliers.empty());

  CalibrationOptions art = opt;
  art.method = Method::kArtificial;
  const Result<Calibration> robust = Calibrate(set.postures, art);
  ASSERT_TRUE(robust) << robust.error();
  std::vector<int> found = robust->outliers;
  std::sort(found.begin(), found.end());
  EXPECT_EQ(found, set.outliers);
  art.robust = false;
  const Result<Calibration> plain = Calibrate(set.postures, art);
  ASSERT_TRUE(plain) << plain.error();
  for (int n = 0; n < kSensors; ++n) {
    EXPECT_EQ(mine->sensors[n].params.ToArray(), plain->sensors[n].params.ToArray());
  }

  const std::string json =
      formats::FormatCalibrationJson({*mine, "2026-12-21T00:00:00Z", ""});
  EXPECT_THAT(json, HasSubstr("\"method\": \"every-posture\""));
  EXPECT_THAT(json, HasSubstr("\"frame\": \"artificial-reference\""));
  const Result<formats::CalibrationFile> back =
      formats::ParseCalibrationJson(json, "every-posture.json");
  ASSERT_TRUE(back) << back.error();
  EXPECT_EQ(back->cal.method, opt.method);
}

TEST(MethodTable, TooFewPosturesForTheNewMethodIsAnError) {
  sim::Scenario s;
  sim::SimulatedSet set = sim::Simulate(s, 1);
  set.postures.resize(9);
  CalibrationOptions opt;
  opt.method = *ParseMethod("every-posture");
  const Result<Calibration> c = Calibrate(set.postures, opt);
  ASSERT_FALSE(c);
  EXPECT_THAT(c.error(), HasSubstr("method every-posture needs at least 10 postures"));
}

}  // namespace
}  // namespace tensorcal::calib
