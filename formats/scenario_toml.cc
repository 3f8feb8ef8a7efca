// Simulation scenarios from TOML.
#include "formats/scenario_toml.h"

#include <toml++/toml.h>

#include <set>

#include "formats/atomic_file.h"
#include "formats/key_table.h"

namespace tensorcal::formats {
namespace {

using calib::kDeg;
using calib::Vec3;

class Reader {
 public:
  explicit Reader(std::string name) : name_(std::move(name)) {}

  std::string At(const toml::node& n, const std::string& key) const {
    return name_ + ":" + std::to_string(n.source().begin.line) + ": " + key + ": ";
  }

  // Checks that a table holds only the allowed keys.
  Status Keys(const toml::table& t, const std::string& path,
              const std::vector<std::string>& allowed) const {
    const std::set<std::string> ok(allowed.begin(), allowed.end());
    for (const auto& [k, v] : t) {
      const std::string key(k.str());
      if (!ok.count(key)) {
        return Error(At(v, path + key) + "unknown key");
      }
    }
    return Status::Ok();
  }

  Status Number(const toml::table& t, const char* key, const std::string& path,
                double* out) const {
    const toml::node* n = t.get(key);
    if (!n) return Status::Ok();
    if (auto v = n->value<double>()) {
      *out = *v;
      return Status::Ok();
    }
    return Error(At(*n, path + key) + "expected a number");
  }

  // A list of `count` numbers.
  Status Numbers(const toml::table& t, const char* key, const std::string& path,
                 size_t count, double* out) const {
    const toml::node* n = t.get(key);
    if (!n) return Status::Ok();
    const toml::array* a = n->as_array();
    bool ok = a && a->size() == count;
    for (size_t j = 0; ok && j < count; ++j) {
      ok = (*a)[j].value<double>().has_value();
      if (ok) out[j] = *(*a)[j].value<double>();
    }
    if (!ok) {
      return Error(At(*n, path + key) + "expected " + std::to_string(count) + " numbers");
    }
    return Status::Ok();
  }

  const toml::table* Table(const toml::table& t, const char* key, Status* st) const {
    const toml::node* n = t.get(key);
    if (!n) return nullptr;
    if (!n->as_table()) *st = Error(At(*n, key) + "expected a table");
    return n->as_table();
  }

 private:
  std::string name_;
};

// A [[sensor]] table's keys: its id, the 12 parameters' file keys
// (calib::kParams) and the temperature coefficients.
std::vector<std::string> SensorKeys() {
  std::vector<std::string> keys = {"id"};
  for (const calib::ParamInfo& p : calib::kParams) keys.push_back(p.file_key);
  keys.insert(keys.end(), {"scale_ppm_per_C", "bias_nT_per_C"});
  return keys;
}

// [site]: the gradient as a full tensor (row-major, 9 numbers, nT/m) or as a
// magnitude and a seed for a random one.
Status ReadSite(const Reader& rd, const toml::table& t, sim::Scenario* s) {
  if (Status st =
          rd.Keys(t, "site.",
                  {"gradient_nT_per_m", "gradient_magnitude_nT_per_m", "gradient_seed"});
      !st) {
    return st;
  }
  if (t.contains("gradient_nT_per_m") && t.contains("gradient_magnitude_nT_per_m")) {
    return Error(rd.At(*t.get("gradient_nT_per_m"), "site.gradient_nT_per_m") +
                 "give either the tensor or a magnitude, not both");
  }
  if (t.contains("gradient_nT_per_m")) {
    Eigen::Matrix<double, 3, 3, Eigen::RowMajor> g;
    if (Status st = rd.Numbers(t, "gradient_nT_per_m", "site.", 9, g.data()); !st) {
      return st;
    }
    s->gradient_nT_per_m = g;
  }
  double magnitude = 0, seed = 1;
  if (Status st = rd.Number(t, "gradient_magnitude_nT_per_m", "site.", &magnitude); !st) {
    return st;
  }
  if (Status st = rd.Number(t, "gradient_seed", "site.", &seed); !st) return st;
  if (!(magnitude >= 0) || !(seed >= 0) || seed != static_cast<uint64_t>(seed)) {
    return Error(
        rd.At(t, "site") +
        "expected gradient_magnitude_nT_per_m ≥ 0 and a whole gradient_seed ≥ 0");
  }
  if (magnitude > 0) {
    s->gradient_nT_per_m = sim::RandomGradient(magnitude, static_cast<uint64_t>(seed));
  }
  return Status::Ok();
}

// The scenario's plain keys; seed, presets, plan.builtin, [[plan.step]],
// [[sensor]], [site] and noise.sensor_each_nT are read by hand below (they depend on each
// other or repeat).
const KeyTable<sim::Scenario>& ScenarioKeys() {
  using S = sim::Scenario;
  static const KeyTable<S> table = [] {
    const S d;
    constexpr double kInf = std::numeric_limits<double>::infinity();
    const KeyRange any, positive{0, kInf, true}, non_negative{0, kInf, false};
    auto pair = [](std::string name, auto field, std::array<double, 2> def,
                   std::string comment) {
      KeySpec s{std::move(name),
                KeyType::kNumberList,
                std::vector<double>{def[0], def[1]},
                KeyRange{0, kInf, false},
                2,
                {},
                std::move(comment),
                Reload::kRestart,
                {}};
      s.check = [](const KeyValue& v) {
        const auto& l = std::get<std::vector<double>>(v);
        return l.size() == 2 && l[0] <= l[1]
                   ? std::string()
                   : std::string("expected [low, high] numbers, 0 ≤ low ≤ high");
      };
      return Key<S>{std::move(s),
                    [field](const S& t) {
                      const auto& a = field(t);
                      return KeyValue(std::vector<double>{a[0], a[1]});
                    },
                    [field](S* t, const KeyValue& v) {
                      const auto& l = std::get<std::vector<double>>(v);
                      field(*t) = {l[0], l[1]};
                    }};
    };
    std::vector<Key<S>> k = {
        Number<S>(
            "field.total_nT", [](auto& s) -> auto& { return s.total_nT; }, d.total_nT,
            positive, "|F| at the start"),
        Number<S>(
            "field.inclination_deg", [](auto& s) -> auto& { return s.inclination_deg; },
            d.inclination_deg, {-90, 90}, ""),
        Number<S>(
            "field.declination_deg", [](auto& s) -> auto& { return s.declination_deg; },
            d.declination_deg, {-180, 360}, ""),
        Number<S>(
            "geometry.baseline_m", [](auto& s) -> auto& { return s.baseline_m; },
            d.baseline_m, positive, ""),
        Number<S>(
            "noise.sensor_nT", [](auto& s) -> auto& { return s.sensor_noise_nT; },
            d.sensor_noise_nT, non_negative, ""),
        Number<S>(
            "noise.tmi_nT", [](auto& s) -> auto& { return s.tmi_noise_nT; },
            d.tmi_noise_nT, non_negative, ""),
        Number<S>(
            "noise.reference_nT", [](auto& s) -> auto& { return s.reference_noise_nT; },
            d.reference_noise_nT, non_negative, ""),
        Number<S>(
            "noise.adc_lsb_nT", [](auto& s) -> auto& { return s.adc_lsb_nT; },
            d.adc_lsb_nT, non_negative, "0: off"),
        Number<S>(
            "drift.rate_nT_per_h", [](auto& s) -> auto& { return s.drift_nT_per_h; },
            d.drift_nT_per_h, any, ""),
        Number<S>(
            "drift.diurnal_amplitude_nT",
            [](auto& s) -> auto& { return s.diurnal_amplitude_nT; },
            d.diurnal_amplitude_nT, any, ""),
        Number<S>(
            "drift.diurnal_period_h", [](auto& s) -> auto& { return s.diurnal_period_h; },
            d.diurnal_period_h, positive, ""),
        Number<S>(
            "outliers.fraction", [](auto& s) -> auto& { return s.outlier_fraction; },
            d.outlier_fraction, {0, 1}, ""),
        pair(
            "outliers.kick_nT", [](auto& s) -> auto& { return s.kick_nT; }, d.kick_nT,
            "a sensor kicked"),
        pair(
            "outliers.tmi_error_nT", [](auto& s) -> auto& { return s.tmi_error_nT; },
            d.tmi_error_nT, "a bad reading"),
        Boolean<S>(
            "output.reference", [](auto& s) -> auto& { return s.write_reference; },
            d.write_reference, ""),
        Boolean<S>(
            "output.attitude", [](auto& s) -> auto& { return s.write_attitude; },
            d.write_attitude, ""),
        Number<S>(
            "plan.seconds_per_posture",
            [](auto& s) -> auto& { return s.seconds_per_posture; }, d.seconds_per_posture,
            non_negative, ""),
    };
    return KeyTable<S>(std::move(k),
                       {"seed", "presets", "plan.builtin", "plan.step", "sensor", "site",
                        "noise.sensor_each_nT", "temperature"});
  }();
  return table;
}

// [temperature]: the heads' temperature over the session (sim::TemperatureProfile);
// `steps` ([[from_s, add_C], …]) is read by hand.
const KeyTable<sim::TemperatureProfile>& TemperatureKeys() {
  using P = sim::TemperatureProfile;
  static const KeyTable<P> table = [] {
    const P d;
    const KeyRange any;
    KeySpec offsets{"temperature.head_offset_C",
                    KeyType::kNumberList,
                    std::vector<double>{0},
                    any,
                    calib::kSensors,
                    {},
                    "added to head 1..4 (one for all, or four)",
                    Reload::kRestart,
                    {}};
    Key<P> head{std::move(offsets),
                [](const P& p) {
                  return KeyValue(std::vector<double>(p.head_offset_C.begin(),
                                                      p.head_offset_C.end()));
                },
                [](P* p, const KeyValue& v) {
                  const auto& l = std::get<std::vector<double>>(v);
                  for (size_t n = 0; n < p->head_offset_C.size(); ++n)
                    p->head_offset_C[n] = l.size() == 1 ? l[0] : l[n];
                }};
    std::vector<Key<P>> k = {
        Number<P>(
            "temperature.reference_C", [](auto& p) -> auto& { return p.reference_C; },
            d.reference_C, any, "T0 of the sensors' true coefficients"),
        Number<P>(
            "temperature.start_C", [](auto& p) -> auto& { return p.start_C; }, d.start_C,
            any, "at the session's start"),
        Number<P>(
            "temperature.ramp_C_per_h", [](auto& p) -> auto& { return p.ramp_C_per_h; },
            d.ramp_C_per_h, any, "linear change"),
        std::move(head),
    };
    return KeyTable<P>(std::move(k));
  }();
  return table;
}

// [temperature] steps = [[from_s, add_C], …]
Status ReadSteps(const Reader& rd, const toml::table& t, sim::TemperatureProfile* p) {
  const toml::node* n = t.get("steps");
  if (!n) return Status::Ok();
  const toml::array* a = n->as_array();
  if (!a) return Error(rd.At(*n, "temperature.steps") + "expected [[from_s, add_C], …]");
  for (const toml::node& e : *a) {
    const toml::array* pair = e.as_array();
    if (!pair || pair->size() != 2 || !(*pair)[0].value<double>() ||
        !(*pair)[1].value<double>())
      return Error(rd.At(e, "temperature.steps") + "expected [from_s, add_C] numbers");
    p->steps.emplace_back(*(*pair)[0].value<double>(), *(*pair)[1].value<double>());
  }
  return Status::Ok();
}

// The profile when the file has a [temperature] table.
Status ReadTemperature(const Reader& rd, const toml::table& root, const std::string& name,
                       sim::Scenario* s) {
  const toml::node* n = root.get("temperature");
  if (!n) return Status::Ok();
  if (!n->as_table()) return Error(rd.At(*n, "temperature") + "expected a table");
  // The profile's keys alone: the rest of the file is the scenario table's.
  std::vector<std::string> others = {"temperature.steps"};
  for (const auto& [k, v] : root)
    if (k.str() != "temperature") others.emplace_back(k.str());
  std::vector<const KeySpec*> specs;
  for (const Key<sim::TemperatureProfile>& k : TemperatureKeys().keys())
    specs.push_back(&k.spec);
  KeyReport report(name);
  sim::TemperatureProfile p = TemperatureKeys().Defaults();
  ReadKeys(specs, others, root, &report,
           [&](size_t i, const KeyValue& v) { TemperatureKeys().keys()[i].set(&p, v); });
  if (!report.problems().empty()) return Error(report.problems().front());
  if (Status st = ReadSteps(rd, *n->as_table(), &p); !st) return st;
  s->temperature = p;
  return Status::Ok();
}

#define TRY(expr)                                             \
  do {                                                        \
    if (Status st_ = (expr); !st_) return Error(st_.error()); \
  } while (0)

// One [[plan.step]] table, its keys checked.
Status ReadPlanStep(const Reader& rd, const toml::node& e, const toml::table* st_t,
                    sim::PlanStep* ps) {
  TRY(rd.Keys(*st_t, "plan.step.",
              {"kind", "axis", "step_deg", "count", "roll_deg", "pitch_deg", "yaw_deg"}));
  const std::string kind =
      st_t->get("kind") ? st_t->get("kind")->value_or<std::string>("") : "";
  if (kind == "sweep") {
    ps->kind = sim::PlanStep::Kind::kSweep;
  } else if (kind == "random") {
    ps->kind = sim::PlanStep::Kind::kRandom;
  } else if (kind == "fixed") {
    ps->kind = sim::PlanStep::Kind::kFixed;
  } else {
    return Error(rd.At(e, "plan.step.kind") +
                 "expected \"sweep\", \"random\" or \"fixed\"");
  }
  if (const toml::node* ax = st_t->get("axis")) {
    const std::string v = ax->value_or<std::string>("");
    if (v != "x" && v != "y" && v != "z") {
      return Error(rd.At(*ax, "plan.step.axis") + "expected \"x\", \"y\" or \"z\"");
    }
    ps->axis = v[0];
  }
  TRY(rd.Number(*st_t, "step_deg", "plan.step.", &ps->step_deg));
  double count = ps->kind == sim::PlanStep::Kind::kFixed ? 1 : 0;
  TRY(rd.Number(*st_t, "count", "plan.step.", &count));
  if (!(count >= 1) || count != static_cast<int>(count)) {
    return Error(rd.At(e, "plan.step.count") + "expected a whole number ≥ 1");
  }
  ps->count = static_cast<int>(count);
  TRY(rd.Number(*st_t, "roll_deg", "plan.step.", &ps->attitude_deg.x()));
  TRY(rd.Number(*st_t, "pitch_deg", "plan.step.", &ps->attitude_deg.y()));
  TRY(rd.Number(*st_t, "yaw_deg", "plan.step.", &ps->attitude_deg.z()));
  return Status::Ok();
}

// [plan]: a built-in plan and [[plan.step]] tables after it.
Status ReadPlan(const Reader& rd, const toml::table& t, sim::Scenario* scenario) {
  sim::Scenario& s = *scenario;
  std::string builtin = t.contains("step") ? "none" : "paper";
  if (const toml::node* n = t.get("builtin")) {
    auto v = n->value<std::string>();
    if (!v || (*v != "paper" && *v != "experiment" && *v != "none")) {
      return Error(rd.At(*n, "plan.builtin") +
                   "expected \"paper\", \"experiment\" or \"none\"");
    }
    builtin = *v;
  }
  s.plan = builtin == "paper"        ? sim::PaperPlan()
           : builtin == "experiment" ? sim::ExperimentPlan()
                                     : std::vector<sim::PlanStep>{};
  if (const toml::node* n = t.get("step")) {
    const toml::array* a = n->as_array();
    if (!a) return Error(rd.At(*n, "plan.step") + "expected [[plan.step]] tables");
    for (const toml::node& e : *a) {
      const toml::table* st_t = e.as_table();
      if (!st_t) return Error(rd.At(e, "plan.step") + "expected a table");
      sim::PlanStep ps;
      TRY(ReadPlanStep(rd, e, st_t, &ps));
      s.plan.push_back(ps);
    }
  }
  return Status::Ok();
}

// [[sensor]] tables: a sensor's parameters over the presets.
Status ReadSensors(const Reader& rd, const toml::table& root, sim::Scenario* scenario) {
  sim::Scenario& s = *scenario;
  if (const toml::node* n = root.get("sensor")) {
    const toml::array* a = n->as_array();
    if (!a) return Error(rd.At(*n, "sensor") + "expected [[sensor]] tables");
    for (const toml::node& e : *a) {
      const toml::table* t = e.as_table();
      if (!t) return Error(rd.At(e, "sensor") + "expected a table");
      TRY(rd.Keys(*t, "sensor.", SensorKeys()));
      const auto id = t->get("id") ? t->get("id")->value<int64_t>() : std::nullopt;
      if (!id || *id < 1 || *id > 4) {
        return Error(rd.At(e, "sensor.id") + "expected id = 1..4");
      }
      auto p = s.sensors[*id - 1].ToArray();
      for (int k = 0; k < 12; ++k) {
        double v = calib::IsAngleParam(k) ? p[k] / kDeg : p[k];
        TRY(rd.Number(*t, calib::kParams[k].file_key, "sensor.", &v));
        p[k] = calib::IsAngleParam(k) ? v * kDeg : v;
      }
      calib::TemperatureCoeffs tc = s.sensors[*id - 1].temp;
      Vec3 ppm = tc.scale_per_C * 1e6;
      TRY(rd.Numbers(*t, "scale_ppm_per_C", "sensor.", 3, ppm.data()));
      TRY(rd.Numbers(*t, "bias_nT_per_C", "sensor.", 3, tc.bias_nT_per_C.data()));
      tc.scale_per_C = ppm * 1e-6;
      s.sensors[*id - 1] = calib::SensorParams::FromArray(p.data());
      s.sensors[*id - 1].temp = tc;
    }
  }
  return Status::Ok();
}

}  // namespace

Result<ScenarioFile> ParseScenarioToml(const std::string& text, const std::string& name) {
  Result<toml::table> parsed = ParseToml(text, name);
  if (!parsed) return Error(parsed.error());
  const toml::table& root = *parsed;
  const Reader rd(name);
  ScenarioFile f;
  sim::Scenario& s = f.scenario;
  {
    KeyReport report(name);
    ScenarioKeys().Read(root, &s, &report);
    if (!report.problems().empty()) return Error(report.problems().front());
  }
  if (const toml::node* n = root.get("seed")) {
    auto v = n->value_exact<int64_t>();
    if (!v || *v < 0) return Error(rd.At(*n, "seed") + "expected a whole number ≥ 0");
    f.seed = static_cast<uint64_t>(*v);
  }
  if (const toml::node* n = root.get("presets")) {
    auto v = n->value<std::string>();
    if (!v || (*v != "paper" && *v != "ideal")) {
      return Error(rd.At(*n, "presets") + "expected \"paper\" or \"ideal\"");
    }
    if (*v == "ideal") s.sensors.fill(calib::SensorParams::Ideal());
  }
  Status st;
  if (const toml::table* t = rd.Table(root, "plan", &st)) TRY(ReadPlan(rd, *t, &s));
  TRY(st);
  TRY(ReadSensors(rd, root, &s));
  if (const toml::table* t = rd.Table(root, "noise", &st);
      t && t->contains("sensor_each_nT")) {
    std::array<double, calib::kSensors> each{};
    TRY(rd.Numbers(*t, "sensor_each_nT", "noise.", each.size(), each.data()));
    s.sensor_noise_each_nT = each;
  }
  TRY(st);
  if (const toml::table* t = rd.Table(root, "site", &st)) TRY(ReadSite(rd, *t, &s));
  TRY(st);
  TRY(ReadTemperature(rd, root, name, &s));
#undef TRY
  std::string why;
  if (!s.IsValid(&why)) return Error(name + ": " + why);
  return f;
}

Result<ScenarioFile> ReadScenarioToml(const std::string& path) {
  Result<std::string> text = ReadFile(path);
  if (!text) return Error(text.error());
  return ParseScenarioToml(*text, path);
}

}  // namespace tensorcal::formats
