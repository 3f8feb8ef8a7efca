// tensorcal targets: survey files → the locate/ chain → a targets file.
#include "cli/targets_tool.h"

#include <algorithm>
#include <cmath>
#include <future>
#include <iostream>
#include <nlohmann/json.hpp>
#include <optional>

#include "cli/record_survey.h"
#include "formats/calibration_json.h"
#include "formats/targets_file.h"
#include "locate/live.h"
#include "locate/local_frame.h"
#include "locate/locate.h"
#include "rig/survey_track.h"

namespace tensorcal::cli {
namespace {

struct TargetsArgs {
  std::vector<std::string> netcdf;
  std::string out, format = "geojson", truth;
  locate::Options o;
} g_tg;
CLI::App* g_tg_cmd = nullptr;

// What every file of the survey must agree on, from the first.
struct SurveyContext {
  std::optional<locate::LocalFrame> frame;
  std::string calibration;
  double baseline_m = 0;
};

// The first file's first fix is the origin of the local frame.
Status Begin(const std::string& path, const rig::SurveyFrames& f, SurveyContext* c,
             locate::Options* o) {
  const nlohmann::json rig = nlohmann::json::parse(f.rig_json, nullptr, false);
  if (!rig.is_object() || !rig.contains("baseline_m") || !rig["baseline_m"].is_number())
    return Error(path + ": attribute 'rig' has no baseline_m");
  c->baseline_m = rig["baseline_m"].get<double>();
  o->baseline_m = c->baseline_m;
  auto cal = formats::ParseCalibrationJson(f.calibration_json,
                                           path + ": attribute 'calibration'");
  if (!cal) return Error(cal.error());
  c->calibration = f.calibration_id;
  std::array<double, 4> noise{};
  bool all = true;
  for (int n = 0; n < 4; ++n) {
    const auto& s = cal->cal.sensors[n].noise_nT;
    all = all && s.has_value() && *s > 0;
    noise[n] = s.value_or(0);
  }
  if (all) o->noise_nT = noise;  // else: the floor from a running MAD of μ
  return Status::Ok();
}

// Frames a block of a file reads at once (four of the writer's chunks), and
// those the locator is given at once: few enough to stay in the cache between
// their conversion and their binning.
constexpr size_t kBlockFrames = 65536, kFeedFrames = 4096;

// Frames [from, from + out->size()) of a block in the local frame, counting those
// with a fix and a heading.
void ToFrames(const rig::SurveyFrames& f, size_t from, SurveyContext* c,
              std::vector<locate::Frame>* out, size_t* fixed, size_t* headed) {
  for (size_t j = 0; j < out->size(); ++j) {
    const size_t k = from + j;
    locate::Frame& fr = (*out)[j];
    fr = locate::Frame{};
    fr.utc_ns = static_cast<int64_t>(std::llround(f.time_s[k] * 1e9));
    if (std::isfinite(f.lat[k]) && std::isfinite(f.lon[k])) {
      if (!c->frame) c->frame.emplace(f.lat[k], f.lon[k]);
      fr.centre_enu = c->frame->ToEnu(f.lat[k], f.lon[k], f.height_m);
      ++*fixed;
    }
    fr.heading_deg = f.heading_deg[k];
    if (std::isfinite(fr.heading_deg)) ++*headed;
    fr.roll_deg = std::isfinite(f.roll_deg[k]) ? f.roll_deg[k] : 0;
    fr.pitch_deg = std::isfinite(f.pitch_deg[k]) ? f.pitch_deg[k] : 0;
    for (int n = 0; n < 4; ++n)
      fr.b[n] = {f.b[3 * n][k], f.b[3 * n + 1][k], f.b[3 * n + 2][k]};
  }
}

// The locator of the survey: made once the first file has set the options.
using Locator = std::optional<locate::LiveLocator>;

// One file, read a block at a time into the locator, which holds a window of the
// track rather than the day; the error names the file and the variable.
Status Feed(const std::string& path, SurveyContext* c, Locator* live) {
  auto reader = rig::SurveyFrameReader::Open(path);
  if (!reader) return Error(reader.error());
  rig::SurveyFrameReader& r = **reader;
  if (!*live) {
    if (Status s = Begin(path, r.header(), c, &g_tg.o); !s) return s;
    live->emplace(g_tg.o);
  }
  // The next block is read on a second thread while the locator takes this one
  // (the reader alone touches the file, one read at a time).
  rig::SurveyFrames block = r.header(), next = r.header();
  auto read = [&r](rig::SurveyFrames* into) { return r.Read(kBlockFrames, into); };
  std::future<Result<size_t>> ahead = std::async(std::launch::async, read, &next);
  std::vector<locate::Frame> frames;
  size_t fixed = 0, headed = 0;
  for (;;) {
    const Result<size_t> n = ahead.get();
    if (!n) return Error(n.error());
    if (*n == 0) break;
    std::swap(block, next);
    ahead = std::async(std::launch::async, read, &next);
    for (size_t from = 0; from < *n; from += kFeedFrames) {
      frames.resize(std::min(kFeedFrames, *n - from));
      ToFrames(block, from, c, &frames, &fixed, &headed);
      (*live)->Add(frames);
    }
  }
  if (fixed == 0)
    return Error(path + ": variable 'lat': none of its " + std::to_string(r.frames()) +
                 " frames has a GNSS fix, so no target can be placed");
  if (headed == 0)
    return Error(path +
                 ": variable 'heading_deg': no frame has a heading (the rig "
                 "stood still, or the receiver gives no course)");
  return Status::Ok();
}

Result<std::vector<formats::TargetRecord>> FindInFiles() {
  SurveyContext c;
  Locator live;
  for (const std::string& path : g_tg.netcdf) {
    if (Status s = Feed(path, &c, &live); !s) return Error(s.error());
  }
  live->Finish();
  const locate::Survey survey = live->Summary();
  std::cerr << "tensorcal targets: " << live->counters().frames << " frames ("
            << survey.skipped_no_fix << " without a fix, " << survey.skipped_no_heading
            << " without a heading): " << survey.candidates << " candidates, "
            << survey.targets.size() << " targets, " << survey.rejected << " rejected\n";
  for (const std::string& why : survey.reasons)
    std::cerr << "tensorcal targets: rejected: " << why << "\n";
  std::vector<formats::TargetRecord> out;
  for (const locate::Target& t : survey.targets) {
    formats::TargetRecord r{t, 0, 0, c.calibration};
    std::tie(r.lat_deg, r.lon_deg) =
        c.frame->ToLatLon(t.position_enu.x(), t.position_enu.y());
    out.push_back(std::move(r));
  }
  return out;
}

// --truth: each buried target of a simulated survey beside the nearest found.
void PrintTruth(const std::vector<formats::TargetRecord>& found) {
  auto c = ReadRigConfig(g_tg.truth);
  if (!c || c->sim_targets.empty()) {
    std::cerr << "tensorcal targets: --truth " << g_tg.truth
              << (c ? ": no [[sim.target]]" : ": " + c.error()) << "\n";
    return;
  }
  const locate::LocalFrame f(c->gnss_sim.origin_lat_deg, c->gnss_sim.origin_lon_deg);
  std::printf("%-6s %8s %8s %7s %9s | %5s %8s %8s %7s %9s %7s\n", "truth", "east_m",
              "north_m", "depth", "|m| A·m²", "found", "east_m", "north_m", "depth",
              "|m| A·m²", "error_m");
  for (size_t k = 0; k < c->sim_targets.size(); ++k) {
    const sim::BuriedTarget& t = c->sim_targets[k];
    const calib::Vec3 p = f.ToEnu(t.lat_deg, t.lon_deg, -t.depth_m);
    std::printf("%-6zu %8.2f %8.2f %7.2f %9.3f | ", k + 1, p.x(), p.y(), t.depth_m,
                t.moment_Am2.norm());
    const formats::TargetRecord* best = nullptr;
    double err = INFINITY;
    for (const formats::TargetRecord& r : found) {
      const calib::Vec3 q = f.ToEnu(r.lat_deg, r.lon_deg, r.target.position_enu.z());
      if ((q - p).norm() < err) err = (q - p).norm(), best = &r;
    }
    if (!best) {
      std::printf("%5s\n", "none");
      continue;
    }
    const calib::Vec3 q =
        f.ToEnu(best->lat_deg, best->lon_deg, best->target.position_enu.z());
    std::printf("%5d %8.2f %8.2f %7.2f %9.3f %7.3f\n", best->target.id, q.x(), q.y(),
                best->target.depth_m(), best->target.moment_enu.norm(), err);
  }
}

int RunTargets() {
  if (g_tg.format != "geojson" && g_tg.format != "csv") {
    std::cerr << "tensorcal targets: --format " << g_tg.format
              << ": expected geojson or csv\n";
    return 1;
  }
  auto found = FindInFiles();
  if (!found) {
    std::cerr << "tensorcal targets: " << found.error() << "\n";
    return 1;
  }
  const auto format = g_tg.format == "csv" ? formats::TargetsFormat::kCsv
                                           : formats::TargetsFormat::kGeoJson;
  if (Status s = formats::WriteTargetsFile(g_tg.out, *found, format); !s) {
    std::cerr << "tensorcal targets: " << s.error() << "\n";
    return 1;
  }
  for (const formats::TargetRecord& r : *found) {
    const locate::Target& t = r.target;
    std::printf(
        "target %d: %.7f %.7f, %.2f m deep (σ %.3f), %.2f A·m², snr %.0f, "
        "dipolarity %.2f\n",
        t.id, r.lat_deg, r.lon_deg, t.depth_m(), t.sigma_enu.z(), t.moment_enu.norm(),
        t.snr, t.dipolarity);
  }
  if (!g_tg.truth.empty()) PrintTruth(*found);
  std::cerr << "wrote " << g_tg.out << " (" << found->size() << " targets)\n";
  return 0;
}

}  // namespace

void AddTargetsTool(CLI::App& app) {
  g_tg_cmd = app.add_subcommand(
      "targets",
      "find and locate buried targets in NetCDF survey files (docs/targets.md)");
  g_tg_cmd->add_option("--netcdf", g_tg.netcdf, "survey file(s), in time order")
      ->required();
  g_tg_cmd->add_option("--out", g_tg.out, "targets file to write")->required();
  g_tg_cmd->add_option("--format", g_tg.format, "geojson | csv")->capture_default_str();
  g_tg_cmd
      ->add_option("--threshold-sigma", g_tg.o.threshold_sigma,
                   "detection threshold in σ of the noise floor")
      ->capture_default_str();
  g_tg_cmd->add_option("--window-m", g_tg.o.window_m, "background and fit window, m")
      ->capture_default_str();
  g_tg_cmd
      ->add_option("--min-separation-m", g_tg.o.min_separation_m,
                   "two targets closer than this are one")
      ->capture_default_str();
  g_tg_cmd->add_option("--max-depth-m", g_tg.o.max_depth_m, "deeper fits are rejected")
      ->capture_default_str();
  g_tg_cmd->add_option("--truth", g_tg.truth,
                       "a simulated survey's config: print its [[sim.target]] beside "
                       "what was found");
}

int RunTargetsTool() {
  if (g_tg_cmd && *g_tg_cmd) return RunTargets();
  return -1;
}

}  // namespace tensorcal::cli
