// The calibration report: one self-contained HTML file an operator reads before
// trusting a calibration (verdict and reasons first, then the evidence).
//
//   ReportInputs in{cal_file, postures, "postures.csv", Digest(csv_text)};
//   Result<std::string> html = RenderReport(in, ReportOptions());
//
// Plots are drawn by gnuplot's SVG terminal and inlined: the page loads nothing.
#pragma once

#include <optional>
#include <string>

#include "calib/posture.h"
#include "common/result.h"
#include "formats/calibration_json.h"

namespace tensorcal::report {

struct ReportInputs {
  formats::CalibrationFile calibration;
  calib::PostureSet postures;
  std::string postures_name;    // shown in the report
  std::string postures_digest;  // formats::Digest of the posture file's bytes
  std::optional<formats::CalibrationFile> previous;  // for the change table
  std::string previous_name;
};

struct ReportOptions {
  // The gnuplot program to run (found on PATH by default).
  std::string gnuplot = "gnuplot";
  // Plot size in SVG units; the page scales plots to its width (A4 when printed).
  int plot_width = 760;
  int plot_height = 330;
};

// Checks that the postures are the calibration's (digest, when the calibration
// records one, else the posture count); the error says which does not match.
Status CheckMatch(const ReportInputs& in);

// The whole HTML page, or an error (inputs that do not match, gnuplot missing
// or failing) naming what went wrong.
Result<std::string> RenderReport(const ReportInputs& in, const ReportOptions& opt);

}  // namespace tensorcal::report
