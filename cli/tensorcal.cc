// The `tensorcal` command: simulate, calibrate, apply and compare posture sets.
#include <glog/logging.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <optional>
#include <sstream>
#include <string>
#include <string_view>
#include <vector>

#include "calib/calibrate.h"
#include "calib/frame_alignment.h"
#include "calib/method_table.h"
#include "calib/metrics.h"
#include "calib/sensor_fit.h"
#include "calib/tensor.h"
#include "cli/batch_heap.h"
#include "cli/capture_tools.h"
#include "cli/cli_manual.h"
#include "cli/device_tools.h"
#include "cli/survey_tools.h"
#include "cli/targets_tool.h"
#include "formats/atomic_file.h"
#include "formats/calibration_json.h"
#include "formats/corrected_csv.h"
#include "formats/csv.h"
#include "formats/posture_csv.h"
#include "formats/quality_gates_toml.h"
#include "formats/scenario_toml.h"
#include "report/report.h"
#include "sim/scenario.h"

namespace tc = tensorcal;
namespace calib = tensorcal::calib;
namespace formats = tensorcal::formats;
namespace sim = tensorcal::sim;

namespace {

// Exit codes: 0 done, 1 bad input or failure, 3 calibration failed its gates.
constexpr int kExitError = 1;
constexpr int kExitQuality = 3;

struct CliError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

template <typename T>
T Need(tc::Result<T> r) {
  if (!r) throw CliError(r.error());
  return std::move(*r);
}
void Need(const tc::Status& s) {
  if (!s) throw CliError(s.error());
}

std::string Fmt(const char* f, double v) {
  char b[64];
  std::snprintf(b, sizeof b, f, v);
  return b;
}

formats::PostureFile LoadPostures(const std::string& path) {
  formats::PostureFile f = Need(formats::ReadPostureCsv(path));
  for (const std::string& w : f.warnings)
    std::cerr << "tensorcal: warning: " << w << "\n";
  return f;
}

// Reads quality gates from the [quality] table of a TOML file.
calib::QualityGates LoadGates(const std::string& path) {
  return Need(formats::ReadGatesToml(path));
}

// ---- simulate -------------------------------------------------------------

struct SimulateArgs {
  bool paper = false;
  bool experiment = false;
  std::string config, out;
  uint64_t seed = 1;
  bool seed_given = false;
};

int Simulate(const SimulateArgs& a) {
  sim::Scenario s;
  uint64_t seed = a.seed;
  if (!a.config.empty()) {
    formats::ScenarioFile f = Need(formats::ReadScenarioToml(a.config));
    s = f.scenario;
    if (f.seed && !a.seed_given) seed = *f.seed;
  } else if (a.experiment) {
    s.plan = sim::ExperimentPlan();
  }
  const sim::SimulatedSet set = sim::Simulate(s, seed);
  std::ostringstream comment;
  comment << "tensorcal simulate: "
          << (a.config.empty()
                  ? (a.experiment ? "paper experiment plan" : "paper scenario")
                  : a.config)
          << ", seed " << seed << ", " << set.postures.size() << " postures";
  Need(formats::WriteFileAtomic(a.out,
                                formats::FormatPostureCsv(set.postures, comment.str())));
  std::cerr << "wrote " << set.postures.size() << " postures to " << a.out << "\n";
  return 0;
}

// ---- calibrate --------------------------------------------------------------

struct CalibrateArgs {
  std::vector<std::string> postures;  // fitted together; ids prefixed when several
  // The default method is calib's (the daemon's sessions use the same one).
  std::string out, method{calib::MethodName(calib::CalibrationOptions().method)}, gates,
      field, temperature_model;
  double baseline = 0.5;
  bool no_robust = false;
  bool no_covariance = false;
};

void PrintSummary(const calib::Calibration& c) {
  std::cout << "method " << calib::MethodName(c.method) << ", " << c.postures
            << " postures, " << c.outliers.size() << " outliers";
  if (!c.outliers.empty()) {
    std::cout << " (";
    for (size_t k = 0; k < c.outliers.size(); ++k) {
      std::cout << (k ? " " : "") << c.outliers[k];
    }
    std::cout << ")";
  }
  std::cout << "\nTMI RMSE nT:";
  for (double v : c.fit.tmi_rmse_nT) std::cout << " " << Fmt("%.4f", v);
  std::cout << "\ntensor RMSE nT/m:";
  for (int j = 0; j < 6; ++j) {
    std::cout << " " << calib::kTensorNames[j] << "="
              << Fmt("%.4f", c.fit.tensor_rmse_nT_per_m[j]);
  }
  std::cout << "\nsolved in " << Fmt("%.3f", c.fit.solve_ms)
            << " ms\nverdict: " << (c.quality.pass ? "pass" : "fail") << "\n";
  for (const std::string& r : c.quality.reasons) std::cout << "  - " << r << "\n";
  for (const std::string& w : c.quality.warnings) std::cout << "  warning: " << w << "\n";
  if (c.site) {
    const calib::SiteGradient& s = *c.site;
    std::cout << "site gradient nT/m (L, " << (s.estimated ? "estimated" : "held at zero")
              << "):";
    for (int r = 0; r < 3; ++r) {
      for (int k = 0; k < 3; ++k) std::cout << " " << Fmt("%.2f", s.g_L(r, k));
    }
    std::cout << "\nnoise nT:";
    for (const calib::SensorCalibration& sc : c.sensors) {
      std::cout << " " << Fmt("%.3f", sc.noise_nT.value_or(0));
    }
    std::cout << "\n";
  }
}

// The posture files read and joined, with the digest of their bytes.
struct Inputs {
  calib::PostureSet postures;
  std::string digest;
  std::string name;  // for messages: the file, or "A + B"
};

// What calibrating these files allocates, about: the posture vector (≈ 0.8 of
// the text) and the calibration's per-sensor columns and references (≈ 1.2),
// measured at 100 000 postures (docs/performance.md).
size_t HeapForPostures(const std::vector<std::string>& paths) {
  size_t text = 0;
  std::error_code ec;
  for (const std::string& p : paths) {
    const auto n = std::filesystem::file_size(p, ec);
    if (!ec) text += n;
  }
  return 2 * text;
}

Inputs LoadInputs(const std::vector<std::string>& paths) {
  Inputs in;
  std::string bytes;  // several files: theirs in order, for the digest
  for (size_t f = 0; f < paths.size(); ++f) {
    // Mapped, not read: see formats::MappedFile
    // (docs/performance.md#reading-posture-csv-files).
    const formats::MappedFile file = Need(formats::MappedFile::Open(paths[f]));
    const std::string_view text = file.text();
    formats::PostureFile pf = Need(formats::ParsePostureCsv(text, paths[f]));
    for (const std::string& w : pf.warnings)
      std::cerr << "tensorcal: warning: " << w << "\n";
    in.name += (f ? " + " : "") + paths[f];
    if (paths.size() == 1) {  // ids as they are, and no copy of the postures
      in.postures = std::move(pf.postures);
      in.digest = formats::Digest(text);
      return in;
    }
    // Ids become FILE·1000000 + id, so an outlier list names the file.
    if (tc::Status s =
            formats::JoinPostures(std::move(pf.postures), f, paths[f], &in.postures);
        !s)
      throw CliError(s.error());
    bytes += text;
  }
  in.digest = formats::Digest(bytes);
  return in;
}

int Calibrate(const CalibrateArgs& a) {
  calib::CalibrationOptions opt;
  const auto method = calib::ParseMethod(a.method);
  if (!method) throw CliError("unknown method '" + a.method + "'");
  opt.method = *method;
  opt.baseline_m = a.baseline;
  opt.robust = !a.no_robust;
  opt.covariance = !a.no_covariance;
  if (!a.gates.empty()) opt.gates = LoadGates(a.gates);
  if (!a.field.empty()) {
    double f, i, d;
    char c1, c2;
    std::istringstream in(a.field);
    if (!(in >> f >> c1 >> i >> c2 >> d) || c1 != ',' || c2 != ',') {
      throw CliError("--field expects TOTAL_nT,INCLINATION_deg,DECLINATION_deg");
    }
    opt.known_field_L = calib::EarthField(f, i * calib::kDeg, d * calib::kDeg);
  }
  if (!a.temperature_model.empty()) {
    opt.lab_temperature = Need(formats::ReadTemperatureModelJson(a.temperature_model));
  }
  std::string why;
  if (!opt.IsValid(&why)) throw CliError(why);
  tc::cli::PrepareHeapForBatch(HeapForPostures(a.postures));
  const Inputs in = LoadInputs(a.postures);
  const int need = calib::MinPostures(opt.method);
  if (static_cast<int>(in.postures.size()) < need) {
    throw CliError(in.name + ": method " + a.method + " needs at least " +
                   std::to_string(need) + " postures, the " +
                   (a.postures.size() > 1 ? "files have " : "file has ") +
                   std::to_string(in.postures.size()));
  }
  tc::Result<calib::Calibration> cal = calib::Calibrate(in.postures, opt);
  if (!cal) throw CliError(in.name + ": " + cal.error());
  formats::CalibrationFile file{*cal, formats::NowIso8601(), in.digest};
  PrintSummary(*cal);
  std::string target = a.out;
  if (!cal->quality.pass && std::filesystem::exists(a.out)) {
    // Never let a failed calibration replace a passing one.
    auto old = formats::ReadCalibrationJson(a.out);
    if (old && old->cal.quality.pass) {
      const std::filesystem::path p(a.out);
      target =
          (p.parent_path() / (p.stem().string() + ".failed" + p.extension().string()))
              .string();
      std::cerr << "tensorcal: " << a.out << " holds a passing calibration; the failed "
                << "one goes to " << target << "\n";
    }
  }
  Need(formats::WriteFileAtomic(target, formats::FormatCalibrationJson(file)));
  std::cerr << "wrote " << target << "\n";
  if (!cal->quality.pass) {
    std::cerr << "tensorcal: calibration failed its quality gates\n";
    return kExitQuality;
  }
  return 0;
}

// ---- apply ------------------------------------------------------------------

// A calibration with a temperature model needs every posture's temperature: its
// own columns, or `fallback` (--temperature) for postures without them.
void NeedTemperatures(const calib::Calibration& cal, const std::string& postures,
                      std::optional<double> fallback, calib::PostureSet* ps) {
  if (!cal.temperature) return;
  for (calib::Posture& p : *ps) {
    if (calib::HeadTemp(p, 0)) continue;
    if (!fallback) {
      throw CliError(postures + ": posture " + std::to_string(p.id) +
                     " has no temperature (temp_C or s1_temp_C … s4_temp_C), but the "
                     "calibration has a temperature model (T0 " +
                     Fmt("%.1f", cal.temperature->t0_C) +
                     " °C): give the heads' temperature with --temperature C");
    }
    p.temp_c = *fallback;
  }
}

// Says how many postures the temperature model corrects by extrapolation beyond
// its calibrated range (the corrected CSV's temp_out_of_range), and how badly.
void WarnExtrapolation(const calib::Calibration& cal, size_t postures,
                       const calib::TemperatureErrorModel::Limits& limits,
                       const formats::Extrapolation& found) {
  if (found.rows == 0) return;
  const calib::TemperatureErrorModel errors(cal);
  const calib::TemperatureModel& m = *cal.temperature;
  std::cerr << "tensorcal: warning: " << found.rows << " of " << postures
            << " postures are beyond the calibrated range " << Fmt("%.1f", m.min_C)
            << ".." << Fmt("%.1f", m.max_C) << " °C"
            << (errors.has_prediction()
                    ? " where the temperature model's predicted error exceeds " +
                          Fmt("%.2f", limits.max_predicted_error_nT) + " nT (up to " +
                          Fmt("%.2f", found.worst_nT) + " nT, heads at " +
                          Fmt("%.1f", found.worst_at_C) + " °C)"
                    : " by more than " + Fmt("%.1f", limits.margin_C) +
                          " °C (the model has no σ to predict its error from)")
            << ": their correction extrapolates (temp_out_of_range in the output)\n";
}

int Apply(const std::string& cal_path, const std::string& postures,
          const std::string& out, std::optional<double> temperature,
          const calib::TemperatureErrorModel::Limits& limits) {
  const formats::CalibrationFile cal = Need(formats::ReadCalibrationJson(cal_path));
  formats::PostureFile pf = LoadPostures(postures);
  NeedTemperatures(cal.cal, postures, temperature, &pf.postures);
  formats::Extrapolation flagged;
  Need(formats::WriteFileAtomic(
      out, formats::FormatCorrectedCsv(cal.cal, pf.postures, limits, &flagged)));
  std::cerr << "wrote " << pf.postures.size() << " corrected postures to " << out << "\n";
  WarnExtrapolation(cal.cal, pf.postures.size(), limits, flagged);
  return 0;
}

// ---- compare ----------------------------------------------------------------

struct Row {
  std::string name;
  calib::SensorSet params;
  bool has_params = true;
  bool identity = false;  // "before calibration": raw readings used as they are
  std::string note;
};

// Every method's row on the postures, the default method's first (the table's
// order), and the postures the default method kept: faulty postures would
// dominate every row's RMSE (the oracle's too), so all rows are scored on those.
std::vector<Row> RunMethods(const calib::PostureSet& ps, double baseline, bool robust,
                            calib::PostureSet* kept) {
  std::vector<Row> rows;
  std::vector<int> excluded;  // the default method's outliers
  rows.push_back({"Before calibration", {}, false, true, ""});
  for (calib::Method m : calib::AllMethods()) {
    calib::CalibrationOptions opt;
    opt.method = m;
    opt.baseline_m = baseline;
    opt.robust = robust;
    opt.covariance = false;
    auto cal = calib::Calibrate(ps, opt);
    Row r{std::string(calib::MethodName(m)), {}, true, false, ""};
    if (!cal) {
      r.has_params = false;
      r.note = cal.error();
    } else {
      for (int n = 0; n < calib::kSensors; ++n) r.params[n] = cal->sensors[n].params;
      if (!cal->outliers.empty())
        r.note = std::to_string(cal->outliers.size()) + " outliers";
      if (m == calib::DefaultMethod()) excluded = cal->outliers;
    }
    rows.push_back(r);
  }
  for (const calib::Posture& p : ps) {
    if (std::find(excluded.begin(), excluded.end(), p.id) == excluded.end()) {
      kept->push_back(p);
    }
  }
  return rows;
}

// Tables 1 and 2: each row's TMI and tensor RMSEs on the kept postures.
void PrintRmseTables(const std::vector<Row>& rows, const calib::PostureSet& kept,
                     double baseline) {
  std::printf(
      "Table 1. TMI RMSE (nT)\n\n| Method | Sensor 1 | Sensor 2 | Sensor 3 | Sensor 4 |\n"
      "|---|---:|---:|---:|---:|\n");
  std::vector<std::array<double, 6>> tensor(rows.size());
  for (size_t r = 0; r < rows.size(); ++r) {
    const Row& row = rows[r];
    if (!row.has_params && !row.identity) {
      std::printf("| %s | %s | | | |\n", row.name.c_str(), row.note.c_str());
      continue;
    }
    calib::RmseAccumulator acc(baseline);
    const calib::Corrector corr(row.params);
    for (const calib::Posture& p : kept) {
      acc.Add(row.identity ? calib::PostureVectors(p.raw) : corr(p), p.tmi);
    }
    const auto t = acc.Tmi();
    tensor[r] = acc.Tensor();
    std::printf("| %s | %.4f | %.4f | %.4f | %.4f |\n", row.name.c_str(), t[0], t[1],
                t[2], t[3]);
  }
  std::printf(
      "\nTable 2. Tensor component RMSE (nT/m)\n\n| Method | Bxx | Bxy | Bxz | Byx | Byy "
      "| Byz |\n"
      "|---|---:|---:|---:|---:|---:|---:|\n");
  for (size_t r = 0; r < rows.size(); ++r) {
    if (!rows[r].has_params && !rows[r].identity) continue;
    std::printf("| %s |", rows[r].name.c_str());
    for (double v : tensor[r]) std::printf(" %.4f |", v);
    std::printf("\n");
  }
}

// Table 3: the presets and the default method's estimates, parameter by parameter.
void PrintParameterTable(const Row& main, const calib::SensorSet& truth) {
  std::printf(
      "\nTable 3. Preset and estimated parameters (angles in °, biases in nT); "
      "PMEA %%\n\n| Parameter | Preset 1 | Preset 2 | Preset 3 | Preset 4 |");
  std::printf(
      " %s 1 | %s 2 | %s 3 | %s 4 | PMEA "
      "|\n|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n",
      main.name.c_str(), main.name.c_str(), main.name.c_str(), main.name.c_str());
  for (int j = 0; j < calib::kSensorParams; ++j) {
    const double u = calib::IsAngleParam(j) ? 1 / calib::kDeg : 1;
    std::printf("| %s |", calib::kParamNames[j]);
    double pmea = 100;
    for (int n = 0; n < 4; ++n) std::printf(" %.4f |", truth[n].ToArray()[j] * u);
    for (int n = 0; n < 4; ++n) {
      const double e = main.params[n].ToArray()[j], p = truth[n].ToArray()[j];
      std::printf(" %.4f |", e * u);
      pmea = std::min(pmea, calib::PmeaTerm(e, p));
    }
    std::printf(" %.2f |\n", main.has_params ? pmea : NAN);
  }
}

// PMEA by method, with and without the output frame's rotation (calib/frame_alignment.h).
void PrintAccuracyTable(const std::vector<Row>& rows, const calib::SensorSet& truth) {
  std::printf(
      "\nPMEA by method (%%): all 48 parameters; all 48 after removing the one "
      "rotation "
      "between the method's output frame and P (a scalar reference cannot observe it); "
      "the "
      "36 intrinsic ones (θ, φ, ψ, c, i); and the relative misalignment between "
      "sensors, "
      "worst pair (°)\n\n| Method | PMEA 48 | PMEA 48 frame-aligned | PMEA 36 | "
      "Relative "
      "misalignment error (°) | Note |\n|---|---:|---:|---:|---:|---|\n");
  for (size_t r = 1; r < rows.size(); ++r) {
    const Row& row = rows[r];
    if (!row.has_params) {
      std::printf("| %s | | | | | %s |\n", row.name.c_str(), row.note.c_str());
      continue;
    }
    const calib::ParameterAccuracy a = calib::CompareParameters(row.params, truth);
    std::printf("| %s | %.3f | %.3f | %.3f | %.5f | %s |\n", row.name.c_str(), a.pmea_all,
                a.pmea_aligned, a.pmea_intrinsic, a.relative_misalignment_deg,
                row.note.c_str());
  }
}

int Compare(const std::string& postures, const std::string& presets, double baseline,
            bool robust) {
  const formats::PostureFile pf = LoadPostures(postures);
  std::optional<calib::SensorSet> truth;
  if (presets == "paper") {
    truth = sim::PaperPresets();
  } else if (!presets.empty()) {
    truth = Need(formats::ReadScenarioToml(presets)).scenario.sensors;
  }
  calib::PostureSet kept;
  std::vector<Row> rows = RunMethods(pf.postures, baseline, robust, &kept);
  if (truth) rows.push_back({"Oracle (presets)", *truth, true, false, ""});
  const size_t excluded = pf.postures.size() - kept.size();
  std::printf("Posture set: %s (%zu postures), baseline %.3f m\n", postures.c_str(),
              pf.postures.size(), baseline);
  if (excluded) {
    std::printf(
        "RMSEs over the %zu postures the default method kept (its %zu outliers are "
        "left out of every row)\n",
        kept.size(), excluded);
  }
  std::printf("\n");
  PrintRmseTables(rows, kept, baseline);
  if (truth) {
    // rows[1]: the default method's (the table lists it first).
    PrintParameterTable(rows[1], *truth);
    PrintAccuracyTable(rows, *truth);
  }
  return 0;
}

// ---- report -----------------------------------------------------------------

int Report(const std::string& cal_path, const std::vector<std::string>& postures,
           const std::string& previous, const std::string& out) {
  tensorcal::report::ReportInputs in;
  in.calibration = Need(formats::ReadCalibrationJson(cal_path));
  Inputs read = LoadInputs(postures);
  in.postures = std::move(read.postures);
  in.postures_name = read.name;
  in.postures_digest = read.digest;
  if (!previous.empty()) {
    in.previous = Need(formats::ReadCalibrationJson(previous));
    in.previous_name = previous;
  }
  const std::string html =
      Need(tensorcal::report::RenderReport(in, tensorcal::report::ReportOptions()));
  Need(formats::WriteFileAtomic(out, html));
  std::cerr << "wrote " << out << " (verdict "
            << (in.calibration.cal.quality.pass ? "pass" : "fail") << ")\n";
  return 0;
}

// ---- the command line ---------------------------------------------------------

// `simulate`; *seed: its --seed, to tell a given seed from the default.
CLI::App* AddSimulate(CLI::App& app, SimulateArgs& a, CLI::Option** seed) {
  auto* sim_cmd = app.add_subcommand(
      "simulate", "synthesise a posture set (docs/spec.md#simulation-of-the-paper)");
  auto* paper = sim_cmd->add_flag("--paper", a.paper, "the paper's scenario (default)");
  auto* exper = sim_cmd->add_flag("--experiment", a.experiment,
                                  "the paper's scenario with its experiment plan "
                                  "(36 about Z + 100 random)");
  auto* cfg = sim_cmd->add_option("--config", a.config, "scenario TOML")
                  ->check(CLI::ExistingFile);
  paper->excludes(cfg);
  exper->excludes(cfg);
  sim_cmd->add_option("--out", a.out, "posture CSV to write")->required();
  *seed = sim_cmd->add_option("--seed", a.seed, "random seed (default 1 or the file's)");
  return sim_cmd;
}

CLI::App* AddCalibrate(CLI::App& app, CalibrateArgs& ca) {
  auto* cal_cmd = app.add_subcommand("calibrate", "estimate the 48 parameters");
  cal_cmd
      ->add_option("--postures", ca.postures,
                   "posture CSV (docs/formats.md#posture-csv); several are fitted "
                   "together, their ids then prefixed by the file's number "
                   "(2000017: file 2, posture 17)")
      ->required();
  cal_cmd->add_option("--out", ca.out, "calibration JSON to write")->required();
  cal_cmd->add_option("--method", ca.method, calib::MethodNames(" | "))
      ->capture_default_str();
  cal_cmd->add_option("--baseline", ca.baseline, "baseline d, m")->capture_default_str();
  cal_cmd->add_option("--gates", ca.gates, "TOML with a [quality] table of gates");
  cal_cmd->add_option("--field", ca.field,
                      "known field TOTAL,INC,DEC (nT, °) for --method vector without "
                      "ref_* columns");
  cal_cmd->add_flag("--no-robust", ca.no_robust,
                    "plain least squares on every posture (the paper's method)");
  cal_cmd->add_flag("--no-covariance", ca.no_covariance, "skip parameter uncertainties");
  cal_cmd
      ->add_option("--temperature-model", ca.temperature_model,
                   "lab temperature coefficients (tensorcal-temperature/1 JSON), held "
                   "when the postures cannot determine them")
      ->check(CLI::ExistingFile);
  return cal_cmd;
}

struct ApplyArgs {
  std::string calibration, postures, out;
  std::optional<double> temperature;
  calib::TemperatureErrorModel::Limits limits;
};

CLI::App* AddApply(CLI::App& app, ApplyArgs& a) {
  auto* apply_cmd = app.add_subcommand(
      "apply", "correct a posture set (docs/formats.md#corrected-csv)");
  apply_cmd->add_option("--calibration", a.calibration, "calibration JSON")->required();
  apply_cmd->add_option("--postures", a.postures, "posture CSV")->required();
  apply_cmd->add_option("--out", a.out, "corrected CSV to write")->required();
  apply_cmd->add_option("--temperature", a.temperature,
                        "heads' temperature, °C, for postures without temperature "
                        "columns (needed with a temperature model)");
  apply_cmd
      ->add_option("--max-temperature-error", a.limits.max_predicted_error_nT,
                   "nT: beyond the calibrated range, a posture whose predicted "
                   "temperature error is above this is out of range")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  apply_cmd
      ->add_option("--temperature-margin", a.limits.margin_C,
                   "°C: without a predicted error (a lab model), out of range beyond "
                   "the calibrated range by more than this")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  return apply_cmd;
}

struct CompareArgs {
  std::string postures, presets;
  double baseline = 0.5;
  bool no_robust = false;
};

CLI::App* AddCompare(CLI::App& app, CompareArgs& a) {
  auto* cmp_cmd =
      app.add_subcommand("compare", "every method side by side (paper Tables 1-3)");
  cmp_cmd->add_option("--postures", a.postures, "posture CSV")->required();
  cmp_cmd->add_option("--presets", a.presets,
                      "true parameters: 'paper' or a scenario TOML");
  cmp_cmd->add_option("--baseline", a.baseline, "baseline d, m")->capture_default_str();
  cmp_cmd->add_flag("--no-robust", a.no_robust, "plain least squares for every method");
  return cmp_cmd;
}

// tensorcal(1), from the parser itself (hidden: the build runs tensorcal --man).
int PrintManual(const CLI::App& app) {
  tensorcal::cli::ManualPage page{
      "tensorcal", 1, "User Commands", "tensorcal " TENSORCAL_VERSION, {}};
  page.extra = {
      {"EXIT STATUS",
       "0 on success; 1 on bad input or an error, with one message naming the file, "
       "line and column; 3 from calibrate when the calibration fails its quality gates "
       "(the file is still written, to NAME.failed.json when a passing one is there)."},
      {"FILES",
       "/usr/share/doc/tensorcal/examples/\n  example scenarios (sim-*.toml), gates.toml "
       "and the daemon's tensorcal.toml\n\n/usr/share/tensorcal/python/\n  the Python "
       "client: pip install /usr/share/tensorcal/python"},
      {"SEE ALSO", "tensorcald(8), tensorcal.toml(5)"}};
  tensorcal::cli::WriteManual(app, page, std::cout);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  // Ceres logs through glog; what it would say is reported to the user as values.
  FLAGS_minloglevel = google::GLOG_FATAL;
  google::InitGoogleLogging(argv[0]);
  CLI::App app{
      "tensorcal: calibration of magnetic gradient tensor rigs (four triaxial "
      "fluxgates on a planar cross)"};
  app.require_subcommand(1);
  app.set_version_flag("--version", "tensorcal " TENSORCAL_VERSION);
  SimulateArgs sa;
  CLI::Option* seed = nullptr;
  CLI::App* sim_cmd = AddSimulate(app, sa, &seed);
  CalibrateArgs ca;
  CLI::App* cal_cmd = AddCalibrate(app, ca);
  ApplyArgs aa;
  CLI::App* apply_cmd = AddApply(app, aa);
  CompareArgs cmp;
  CLI::App* cmp_cmd = AddCompare(app, cmp);

  std::string rp_cal, rp_prev, rp_out;
  std::vector<std::string> rp_post;
  auto* rep_cmd = app.add_subcommand("report", "the HTML report an operator reads");
  rep_cmd->add_option("--calibration", rp_cal, "calibration JSON")->required();
  rep_cmd->add_option("--postures", rp_post, "the posture CSVs it was made from")
      ->required();
  rep_cmd->add_option("--previous", rp_prev, "an earlier calibration to compare with");
  rep_cmd->add_option("--out", rp_out, "HTML file to write")->required();

  tensorcal::cli::AddDeviceTools(app);
  tensorcal::cli::AddCaptureTools(app);
  tensorcal::cli::AddSurveyTools(app);
  tensorcal::cli::AddTargetsTool(app);

  if (argc == 2 && std::string_view(argv[1]) == "--man") return PrintManual(app);
  try {
    app.parse(argc, argv);
    sa.seed_given = seed->count() > 0;
    if (*sim_cmd) return Simulate(sa);
    if (*cal_cmd) return Calibrate(ca);
    if (*apply_cmd)
      return Apply(aa.calibration, aa.postures, aa.out, aa.temperature, aa.limits);
    if (const int code = tensorcal::cli::RunDeviceTools(); code >= 0) return code;
    if (const int code = tensorcal::cli::RunCaptureTools(); code >= 0) return code;
    if (const int code = tensorcal::cli::RunSurveyTools(); code >= 0) return code;
    if (const int code = tensorcal::cli::RunTargetsTool(); code >= 0) return code;
    if (*rep_cmd) return Report(rp_cal, rp_post, rp_prev, rp_out);
    if (*cmp_cmd) return Compare(cmp.postures, cmp.presets, cmp.baseline, !cmp.no_robust);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  } catch (const CliError& e) {
    std::cerr << "tensorcal: error: " << e.what() << "\n";
    return kExitError;
  } catch (const std::exception& e) {
    std::cerr << "tensorcal: error: " << e.what() << "\n";
    return kExitError;
  }
  return kExitError;
}
