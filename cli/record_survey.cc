// record-sim --config: the survey world through the simulated card and receiver.
#include "cli/record_survey.h"

#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "capture/capture.h"
#include "daemon/config.h"
#include "drivers/adc/sim_adc.h"
#include "drivers/gnss/gnss.h"
#include "drivers/tmi/sim_tmi.h"
#include "formats/scenario_toml.h"
#include "sim/survey_world.h"

namespace tensorcal::cli {
namespace {

// A fixed clock, so that the same command always writes the same capture.
constexpr int64_t kMono0 = 1'000'000'000'000;
constexpr int64_t kUtc0 = 1797120000LL * 1'000'000'000;  // 2026-12-13T00:00:00Z

drivers::Timestamp At(double t) {
  const auto ns = static_cast<int64_t>(std::llround(t * 1e9));
  return {kMono0 + ns, kUtc0 + ns};
}

struct Survey {
  daemon::Config config;
  sim::Scenario scenario;
  sim::SurveyWorld world;
};

Result<Survey> LoadSurvey(const RecordSurveyArgs& a) {
  auto config = ReadRigConfig(a.config);
  if (!config) return Error(config.error());
  Survey s{std::move(*config), {}, {}};
  daemon::Config& c = s.config;
  if (c.gnss_driver != "sim")
    return Error(a.config +
                 ": [gnss] driver = \"sim\" is needed: it is the survey's path");
  if (a.rate) c.adc.rate_hz = c.rig.rate_hz = *a.rate;
  const std::string scenario = a.scenario.value_or(c.sim_scenario);
  if (!scenario.empty()) {
    auto f = formats::ReadScenarioToml(scenario);
    if (!f) return Error(f.error());
    s.scenario = f->scenario;
  }
  s.scenario.baseline_m = c.rig.baseline_m;
  s.world = {c.gnss_sim, c.height_m, c.sim_targets};
  std::string why;
  if (!c.adc.IsValid(&why) || !c.rig.IsValid(&why)) return Error(a.config + ": " + why);
  return s;
}

std::string Header(const Survey& s, const RecordSurveyArgs& a) {
  nlohmann::ordered_json h;
  h["format"] = "tensorcal-capture/1";
  h["rig"] = nlohmann::json::parse(s.config.rig.ToJson());
  h["devices"] = {{"adc", "adc sim"}, {"tmi", "sim (gsm19)"}, {"gnss", "gnss sim"}};
  h["gnss"] = {{"device", "gnss sim"},
               {"stale_s", s.config.gnss_stale_s},
               {"heading_offset_deg", s.config.gnss_heading_offset_deg}};
  h["made_by"] = "tensorcal record-sim --config " + a.config + " --seconds " +
                 std::to_string(a.seconds) + " --seed " + std::to_string(a.seed);
  return h.dump();
}

// The simulated card sampling the survey's world as fast as it can; s outlives it.
drivers::adc::SimAdcOptions SimAdcFor(const Survey& s, uint64_t seed) {
  drivers::adc::SimAdcOptions so;
  so.adc = s.config.adc;
  so.nt_per_v = s.config.rig.nt_per_v;
  so.scenario = s.scenario;
  so.real_time = false;
  so.seed = seed;
  so.fields = [&s](double t) { return sim::FieldsInPlatform(s.scenario, s.world, t); };
  return so;
}

}  // namespace

Result<daemon::Config> ReadRigConfig(const std::string& path) {
  std::ifstream in(path);
  if (!in) return Error(path + ": cannot open");
  std::stringstream text;
  text << in.rdbuf();
  daemon::ConfigCheck check = daemon::CheckConfigText(text.str(), path);
  if (!check.ok()) return Error(check.problems.front());
  return std::move(check.config);
}

int RecordSurvey(const RecordSurveyArgs& a) {
  auto survey = LoadSurvey(a);
  if (!survey) {
    std::cerr << "tensorcal record-sim: " << survey.error() << "\n";
    return 1;
  }
  const Survey& s = *survey;
  auto w = capture::CaptureWriter::Create(a.out, Header(s, a));
  if (!w) {
    std::cerr << "tensorcal record-sim: " << w.error() << "\n";
    return 1;
  }
  auto adc = drivers::adc::MakeSimAdc(SimAdcFor(s, a.seed));
  if (Status st = adc->Start(); !st) {
    std::cerr << "tensorcal record-sim: " << st.error() << "\n";
    return 1;
  }
  const double rate = s.config.adc.rate_hz, fix_rate = s.config.gnss_sim.rate_hz;
  const auto total = static_cast<uint64_t>(a.seconds * rate);
  uint64_t frames = 0, next_fix = 0, next_tmi = 0;
  (*w)->Add(capture::EventRecord(At(0), R"({"event":"record-sim start"})"));
  while (frames < total) {
    std::vector<drivers::adc::AdcBlock> blocks;
    if (Status st = adc->Poll(50, &blocks, nullptr); !st) {
      std::cerr << "tensorcal record-sim: " << st.error() << "\n";
      return 1;
    }
    for (drivers::adc::AdcBlock& b : blocks) {
      // The block's time is its last frame's (the processing path counts back
      // from it), so every frame is stamped with the instant the world was sampled.
      const double t_end = static_cast<double>(b.first_frame + b.frames() - 1) / rate;
      b.at = At(t_end);
      // The fixes up to one past the block, so that every frame lies between two.
      for (; next_fix / fix_rate <= t_end + 1 / fix_rate; ++next_fix)
        (*w)->Add(capture::GnssRecord(drivers::gnss::SimFix(
            s.config.gnss_sim, next_fix / fix_rate, At(next_fix / fix_rate).utc_ns,
            At(next_fix / fix_rate))));
      for (; next_tmi / 2.0 <= t_end; ++next_tmi) {  // the magnetometer at 2 Hz
        const double t = next_tmi / 2.0;
        (*w)->Add(capture::TmiLineRecord(
            At(t), drivers::tmi::SimTmi::FormatLine(drivers::tmi::LineFormat::kGsm19, t,
                                                    sim::TotalFieldAt(s.scenario, t), 99)
                       .substr(0, 21)));
      }
      frames += b.frames();
      (*w)->Add(capture::AdcRecord(b));
    }
  }
  (*w)->Add(capture::EventRecord(At(a.seconds), R"({"event":"record-sim end"})"));
  if (Status st = (*w)->Flush(); !st) {
    std::cerr << "tensorcal record-sim: " << st.error() << "\n";
    return 1;
  }
  std::cerr << "wrote " << a.out << " (" << frames << " frames, " << next_fix
            << " fixes, " << s.world.targets.size() << " buried targets, "
            << (*w)->bytes_written() << " bytes)\n";
  return 0;
}

}  // namespace tensorcal::cli
