// Survey tools: the map of a NetCDF survey file.
#include "cli/survey_tools.h"

#include <iostream>

#include "report/gnuplot.h"
#include "rig/survey_track.h"

namespace tensorcal::cli {
namespace {

struct MapArgs {
  std::string netcdf, out = "survey-map.png", gnuplot = "gnuplot";
  int width = 1000, height = 800;
} g_map;
CLI::App* g_map_cmd = nullptr;

int RunSurveyMap() {
  auto track = rig::ReadSurveyTrack(g_map.netcdf);
  if (!track) {
    std::cerr << "tensorcal survey-map: " << track.error() << "\n";
    return 1;
  }
  if (track->lat.empty()) {
    std::cerr << "tensorcal survey-map: " << g_map.netcdf << ": none of its "
              << track->frames << " frames has a position (fix ≥ 2): nothing to map\n";
    return 1;
  }
  report::MapOptions o;
  o.gnuplot = g_map.gnuplot;
  o.width = g_map.width;
  o.height = g_map.height;
  o.title = "tensor invariant along the survey lines: " + g_map.netcdf;
  if (Status s = report::PlotMap(track->lon, track->lat, track->invariant, g_map.out, o);
      !s) {
    std::cerr << "tensorcal survey-map: " << s.error() << "\n";
    return 1;
  }
  std::cerr << g_map.out << ": " << track->lat.size() << " of " << track->frames
            << " frames mapped (the others have no fix)\n";
  return 0;
}

}  // namespace

void AddSurveyTools(CLI::App& app) {
  g_map_cmd = app.add_subcommand(
      "survey-map", "map the tensor invariant along the lines of a NetCDF survey file");
  g_map_cmd
      ->add_option("--netcdf", g_map.netcdf, "survey file (replay's or tensorcald's)")
      ->required();
  g_map_cmd->add_option("--out", g_map.out, "PNG to write")->capture_default_str();
  g_map_cmd->add_option("--gnuplot", g_map.gnuplot, "the gnuplot program")
      ->capture_default_str();
  g_map_cmd->add_option("--width", g_map.width, "pixels")->capture_default_str();
  g_map_cmd->add_option("--height", g_map.height, "pixels")->capture_default_str();
}

int RunSurveyTools() {
  if (g_map_cmd && *g_map_cmd) return RunSurveyMap();
  return -1;
}

}  // namespace tensorcal::cli
