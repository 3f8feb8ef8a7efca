// Survey tools: the map of a day's NetCDF survey files, with its targets.
#include "cli/survey_tools.h"

#include <cstdio>
#include <iostream>

#include "cli/record_survey.h"
#include "formats/targets_file.h"
#include "locate/local_frame.h"
#include "report/gnuplot.h"
#include "rig/survey_track.h"

namespace tensorcal::cli {
namespace {

struct MapArgs {
  std::vector<std::string> netcdf;
  std::string out = "survey-map.png", gnuplot = "gnuplot", targets, truth;
  int width = 1000, height = 800;
} g_map;
CLI::App* g_map_cmd = nullptr;

// The positioned frames of every file, in local metres from the first fix.
struct LocalTrack {
  std::optional<locate::LocalFrame> frame;
  std::vector<double> east, north, value;
  size_t frames = 0;
};

Status AddFile(const std::string& path, LocalTrack* t) {
  auto track = rig::ReadSurveyTrack(path);
  if (!track) return Error(track.error());
  if (track->lat.empty())
    return Error(path + ": none of its " + std::to_string(track->frames) +
                 " frames has a position (fix ≥ 2): nothing to map");
  if (!t->frame) t->frame.emplace(track->lat.front(), track->lon.front());
  for (size_t k = 0; k < track->lat.size(); ++k) {
    const calib::Vec3 p = t->frame->ToEnu(track->lat[k], track->lon[k]);
    t->east.push_back(p.x());
    t->north.push_back(p.y());
    t->value.push_back(track->invariant[k]);
  }
  t->frames += track->frames;
  return Status::Ok();
}

// --targets and --truth as markers in the track's frame.
Status AddMarkers(const LocalTrack& t, report::MapOptions* o) {
  if (!g_map.targets.empty()) {
    auto found = formats::ReadTargetsGeoJson(g_map.targets);
    if (!found) return Error(found.error());
    for (const formats::TargetRecord& r : *found) {
      const calib::Vec3 p = t.frame->ToEnu(r.lat_deg, r.lon_deg);
      char label[64];
      std::snprintf(label, sizeof label, "%d: %.2f m", r.target.id, r.target.depth_m());
      o->found.push_back({p.x(), p.y(), r.target.sigma_enu.head<2>().norm(), label});
    }
  }
  if (!g_map.truth.empty()) {
    auto c = ReadRigConfig(g_map.truth);
    if (!c) return Error(c.error());
    for (const sim::BuriedTarget& b : c->sim_targets) {
      const calib::Vec3 p = t.frame->ToEnu(b.lat_deg, b.lon_deg);
      o->truth.push_back({p.x(), p.y(), 0, ""});
    }
  }
  return Status::Ok();
}

int RunSurveyMap() {
  LocalTrack t;
  report::MapOptions o;
  Status s = Status::Ok();
  for (const std::string& path : g_map.netcdf)
    if (s) s = AddFile(path, &t);
  if (s) s = AddMarkers(t, &o);
  if (!s) {
    std::cerr << "tensorcal survey-map: " << s.error() << "\n";
    return 1;
  }
  o.gnuplot = g_map.gnuplot;
  o.width = g_map.width;
  o.height = g_map.height;
  char origin[96];
  std::snprintf(origin, sizeof origin, "origin %.6f°N %.6f°E", t.frame->lat0(),
                t.frame->lon0());
  o.title = "tensor invariant along the survey lines, " + std::string(origin) +
            (o.found.empty() ? "" : ", " + std::to_string(o.found.size()) + " targets");
  if (s = report::PlotMap(t.east, t.north, t.value, g_map.out, o); !s) {
    std::cerr << "tensorcal survey-map: " << s.error() << "\n";
    return 1;
  }
  std::cerr << g_map.out << ": " << t.east.size() << " of " << t.frames
            << " frames mapped (the others have no fix)\n";
  return 0;
}

}  // namespace

void AddSurveyTools(CLI::App& app) {
  g_map_cmd = app.add_subcommand(
      "survey-map", "map the tensor invariant along a survey's lines, with its targets");
  g_map_cmd
      ->add_option("--netcdf", g_map.netcdf,
                   "survey file(s) (replay's or tensorcald's), a day's in time order")
      ->required();
  g_map_cmd->add_option("--out", g_map.out, "PNG to write")->capture_default_str();
  g_map_cmd->add_option("--targets", g_map.targets,
                        "a targets GeoJSON (tensorcal targets) to mark with id and 1σ");
  g_map_cmd->add_option("--truth", g_map.truth,
                        "a simulated survey's config: mark its [[sim.target]]");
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
