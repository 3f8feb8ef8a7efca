// The calibration JSON of SPEC §9.2 (format "tensorcal-calibration/1").
//
// Beyond SPEC's members the writer adds, as SPEC allows: "stddev" objects beside
// each parameter set (same keys), "outliers" (posture ids), "quality" (verdict,
// reasons, coverage, condition), "frame" (what the output frame is), "software".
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

// The current time as ISO 8601 UTC with seconds ("2026-12-13T04:05:06Z").
std::string NowIso8601();
// FNV-1a 64 of a byte string, as 16 hex digits (a cheap input fingerprint).
std::string Digest(std::string_view bytes);

}  // namespace tensorcal::formats
