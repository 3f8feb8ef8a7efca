// The calibration JSON of docs/formats.md#calibration-json (format
// "tensorcal-calibration/1").
//
// Beyond the members the method needs, the writer adds (readers ignore what they
// do not know): "stddev" objects beside
// each parameter set (same keys), "outliers" (posture ids), "quality" (verdict,
// reasons, coverage, condition), "frame" (what the output frame is), "software".
// With a temperature model every sensor has "temperature": {t0_C,
// scale_ppm_per_C[3], bias_nT_per_C[3], stddev {same keys} when fitted,
// common_stddev {same keys: the σ of the reference's drift, which every sensor's
// coefficients share} when fitted, source ("fitted", "lab" or "held-zero"),
// range_C [min, max], why when not fitted}.
// The reader ignores members it does not know and rejects any other format.
#pragma once

#include <string>
#include <string_view>

#include "calib/calibrate.h"
#include "common/result.h"

namespace tensorcal::formats {

inline constexpr const char* kCalibrationFormat = "tensorcal-calibration/1";

struct CalibrationFile {
  calib::Calibration cal;
  std::string created;       // ISO 8601 UTC
  std::string input_digest;  // of the posture file, when known
};

std::string FormatCalibrationJson(const CalibrationFile& file);
Result<CalibrationFile> ParseCalibrationJson(const std::string& text,
                                             const std::string& name);
Result<CalibrationFile> ReadCalibrationJson(const std::string& path);

// A lab characterisation's temperature coefficients (`calibrate
// --temperature-model`), sensors 1..4: a file of format "tensorcal-temperature/1",
//   {"format": "tensorcal-temperature/1", "sensors": [
//     {"id": 1, "scale_ppm_per_C": [12, 15, 9], "bias_nT_per_C": [0.3, -0.2, 0.5]},
//     … ids 2, 3, 4 ]}
// or a calibration JSON with a temperature model (its coefficients are taken).
inline constexpr const char* kTemperatureModelFormat = "tensorcal-temperature/1";
using LabTemperature = std::array<calib::TemperatureCoeffs, calib::kSensors>;
Result<LabTemperature> ParseTemperatureModelJson(const std::string& text,
                                                 const std::string& name);
Result<LabTemperature> ReadTemperatureModelJson(const std::string& path);

// sensors[].temperature.source: "fitted", "lab" or "held-zero".
const char* TemperatureSourceName(calib::TemperatureModel::Source s);

// The current time as ISO 8601 UTC with seconds ("2026-12-13T04:05:06Z").
std::string NowIso8601();
// FNV-1a 64 of a byte string, as 16 hex digits (a cheap input fingerprint).
std::string Digest(std::string_view bytes);

}  // namespace tensorcal::formats
