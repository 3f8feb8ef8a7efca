// Running gnuplot: the one place the report and the survey map start it.
#pragma once

#include <string>
#include <vector>

#include "common/result.h"

namespace tensorcal::report {

// Runs `gnuplot` (a program name or path) on the script and returns what it
// wrote to stdout; an error says when gnuplot is missing (the package to
// install) or quotes what it printed on stderr.
Result<std::string> RunGnuplot(const std::string& script, const std::string& gnuplot);

// A map of `value` along the survey lines in local metres east and north of an
// origin (which the title names in lat/lon), colour-coded, with the targets
// found (a circle of their 1σ, and their id) and, for a simulation, the truth
// (crosses), written as a PNG to out_png by gnuplot's pngcairo terminal.
struct MapMarker {
  double east_m = 0, north_m = 0;
  double sigma_m = 0;  // horizontal 1σ: the circle's radius (0: none)
  std::string label;
};
struct MapOptions {
  std::string gnuplot = "gnuplot";  // the program, found on PATH by default
  std::string title = "tensor invariant along the survey lines";
  std::string value_label = "√(−I1), nT/m";
  int width = 1000, height = 800;  // pixels
  std::vector<MapMarker> found, truth;
  bool IsValid(std::string* error) const;
};
Status PlotMap(const std::vector<double>& east_m, const std::vector<double>& north_m,
               const std::vector<double>& value, const std::string& out_png,
               const MapOptions& opt);

}  // namespace tensorcal::report
