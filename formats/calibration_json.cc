// The calibration JSON (docs/formats.md#calibration-json).
#include "formats/calibration_json.h"

#include <cstdio>
#include <ctime>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include "calib/method_table.h"
#include "formats/atomic_file.h"

namespace tensorcal::formats {
namespace {

using calib::kDeg;
using calib::kSensorParams;
using json = nlohmann::ordered_json;

// File keys of the 12 parameters (docs/formats.md#calibration-json), units: degrees, 1,
// nT.
const char* ParamKey(int j) { return calib::kParams[j].file_key; }

double ToFile(int j, double v) { return calib::IsAngleParam(j) ? v / kDeg : v; }
double FromFile(int j, double v) { return calib::IsAngleParam(j) ? v * kDeg : v; }

json ParamsJson(const std::array<double, kSensorParams>& p, int count) {
  json o = json::object();
  for (int j = 0; j < count; ++j) o[ParamKey(j)] = ToFile(j, p[j]);
  return o;
}

json MatrixJson(const calib::Mat3& m) {
  json a = json::array();
  for (int r = 0; r < 3; ++r) a.push_back({m(r, 0), m(r, 1), m(r, 2)});
  return a;
}

calib::Mat3 MatrixFromJson(const json& a) {
  calib::Mat3 m;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) m(r, c) = a.at(r).at(c).get<double>();
  }
  return m;
}

// The joint method's site: gradient in L with its σ and identifiability.
json SiteJson(const calib::SiteGradient& s) {
  json o;
  o["gradient_estimated"] = s.estimated;
  o["gradient_nT_per_m"] = MatrixJson(s.g_L);
  if (s.stddev) o["gradient_stddev_nT_per_m"] = MatrixJson(*s.stddev);
  if (s.estimated) {
    o["gradient_max_correlation"] = s.max_correlation;
    o["gradient_confounded"] = s.confounded;
    o["frame_to_platform_deg"] = s.frame_to_platform_deg;
  } else {
    o["unmodelled_gradient_nT_per_m"] = s.unmodelled_nT_per_m;
    o["unmodelled_gradient_z"] = s.unmodelled_z;
  }
  return o;
}

calib::SiteGradient SiteFromJson(const json& o) {
  calib::SiteGradient s;
  s.estimated = o.value("gradient_estimated", false);
  s.g_L = MatrixFromJson(o.at("gradient_nT_per_m"));
  if (o.contains("gradient_stddev_nT_per_m")) {
    s.stddev = MatrixFromJson(o["gradient_stddev_nT_per_m"]);
  }
  s.max_correlation = o.value("gradient_max_correlation", 0.0);
  s.confounded = o.value("gradient_confounded", "");
  s.frame_to_platform_deg = o.value("frame_to_platform_deg", 0.0);
  s.unmodelled_nT_per_m = o.value("unmodelled_gradient_nT_per_m", 0.0);
  s.unmodelled_z = o.value("unmodelled_gradient_z", 0.0);
  return s;
}

const char* SourceName(calib::TemperatureModel::Source s) {
  switch (s) {
    case calib::TemperatureModel::Source::kFitted:
      return "fitted";
    case calib::TemperatureModel::Source::kLab:
      return "lab";
    case calib::TemperatureModel::Source::kHeldZero:
      return "held-zero";
  }
  return "?";
}

json Vec3Json(const calib::Vec3& v, double unit) {
  return json::array({v.x() * unit, v.y() * unit, v.z() * unit});
}

calib::Vec3 Vec3FromJson(const json& a, double unit) {
  if (!a.is_array() || a.size() != 3) throw std::invalid_argument("expected 3 numbers");
  return calib::Vec3(a[0].get<double>(), a[1].get<double>(), a[2].get<double>()) / unit;
}

// sensors[].temperature: the coefficients in ppm/°C and nT/°C, their σ
// when fitted (conditional on the reference), the reference's own drift σ that
// they share (common_stddev), and the model's T₀, source and temperature range.
json TemperatureJson(const calib::TemperatureModel& m,
                     const calib::SensorCalibration& s) {
  json o;
  o["t0_C"] = m.t0_C;
  o["scale_ppm_per_C"] = Vec3Json(s.params.temp.scale_per_C, 1e6);
  o["bias_nT_per_C"] = Vec3Json(s.params.temp.bias_nT_per_C, 1);
  if (s.temp_stddev) {
    const auto& sd = *s.temp_stddev;
    o["stddev"] = {{"scale_ppm_per_C", {sd[0] * 1e6, sd[1] * 1e6, sd[2] * 1e6}},
                   {"bias_nT_per_C", {sd[3], sd[4], sd[5]}}};
  }
  if (m.common_stddev) {  // an added member: readers before it ignore it
    const auto& sd = *m.common_stddev;
    o["common_stddev"] = {{"scale_ppm_per_C", {sd[0] * 1e6, sd[1] * 1e6, sd[2] * 1e6}},
                          {"bias_nT_per_C", {sd[3], sd[4], sd[5]}}};
  }
  o["source"] = SourceName(m.source);
  o["range_C"] = {m.min_C, m.max_C};
  if (!m.why.empty()) o["why"] = m.why;
  return o;
}

calib::TemperatureCoeffs CoeffsFromJson(const json& o) {
  calib::TemperatureCoeffs t;
  t.scale_per_C = Vec3FromJson(o.at("scale_ppm_per_C"), 1e6);
  t.bias_nT_per_C = Vec3FromJson(o.at("bias_nT_per_C"), 1);
  return t;
}

// Reads one sensor's temperature object into s and, from sensor 1, the model.
void TemperatureFromJson(const json& o, int n, calib::SensorCalibration* s,
                         std::optional<calib::TemperatureModel>* model) {
  s->params.temp = CoeffsFromJson(o);
  if (o.contains("stddev")) {
    const calib::Vec3 sc = Vec3FromJson(o["stddev"].at("scale_ppm_per_C"), 1e6);
    const calib::Vec3 bi = Vec3FromJson(o["stddev"].at("bias_nT_per_C"), 1);
    s->temp_stddev =
        std::array<double, 6>{sc.x(), sc.y(), sc.z(), bi.x(), bi.y(), bi.z()};
  }
  if (n != 0) return;
  calib::TemperatureModel m;
  m.t0_C = o.at("t0_C").get<double>();
  const std::string source = o.value("source", "fitted");
  if (source == "lab") {
    m.source = calib::TemperatureModel::Source::kLab;
  } else if (source == "held-zero") {
    m.source = calib::TemperatureModel::Source::kHeldZero;
  } else if (source == "fitted") {
    m.source = calib::TemperatureModel::Source::kFitted;
  } else {
    throw std::invalid_argument("temperature source '" + source + "' is unknown");
  }
  if (o.contains("range_C")) {
    m.min_C = o["range_C"].at(0).get<double>();
    m.max_C = o["range_C"].at(1).get<double>();
  }
  if (o.contains("common_stddev")) {
    const calib::Vec3 sc = Vec3FromJson(o["common_stddev"].at("scale_ppm_per_C"), 1e6);
    const calib::Vec3 bi = Vec3FromJson(o["common_stddev"].at("bias_nT_per_C"), 1);
    m.common_stddev =
        std::array<double, 6>{sc.x(), sc.y(), sc.z(), bi.x(), bi.y(), bi.z()};
  }
  m.why = o.value("why", "");
  *model = m;
}

}  // namespace

std::string NowIso8601() {
  const std::time_t t = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&t, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

std::string Digest(std::string_view bytes) {
  uint64_t h = 1469598103934665603ull;
  for (unsigned char c : bytes) {
    h ^= c;
    h *= 1099511628211ull;
  }
  char buf[24];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(h));
  return std::string("fnv1a64:") + buf;
}

std::string FormatCalibrationJson(const CalibrationFile& file) {
  const calib::Calibration& c = file.cal;
  json j;
  j["format"] = kCalibrationFormat;
  j["method"] = std::string(calib::MethodName(c.method));
  j["created"] = file.created;
  j["layout"] = c.layout;
  j["baseline_m"] = c.baseline_m;
  j["postures"] = c.postures;
  j["frame"] = std::string(calib::RowOf(c.method).frame);
  if (c.reference) {
    const calib::SensorParams& p = c.reference->params;
    j["reference"] = ParamsJson(p.ToArray(), 9);
    if (c.reference->stddev) {
      std::array<double, kSensorParams> sd{};
      std::copy(c.reference->stddev->begin(), c.reference->stddev->end(), sd.begin());
      j["reference"]["stddev"] = ParamsJson(sd, 9);
    }
  }
  j["sensors"] = json::array();
  for (const calib::SensorCalibration& s : c.sensors) {
    json o = {{"id", s.id}};
    o.update(ParamsJson(s.params.ToArray(), kSensorParams));
    if (s.stddev) o["stddev"] = ParamsJson(*s.stddev, kSensorParams);
    if (s.noise_nT) o["noise_nT"] = *s.noise_nT;
    if (c.temperature) o["temperature"] = TemperatureJson(*c.temperature, s);
    j["sensors"].push_back(o);
  }
  json fit;
  fit["tmi_rmse_nT"] = c.fit.tmi_rmse_nT;
  json t = json::object();
  for (int k = 0; k < 6; ++k) t[calib::kTensorNames[k]] = c.fit.tensor_rmse_nT_per_m[k];
  fit["tensor_rmse_nT_per_m"] = t;
  fit["converged"] = c.fit.converged;
  fit["solve_ms"] = c.fit.solve_ms;
  j["fit"] = fit;
  if (c.site) j["site"] = SiteJson(*c.site);
  j["outliers"] = c.outliers;
  j["quality"] = {{"verdict", c.quality.pass ? "pass" : "fail"},
                  {"reasons", c.quality.reasons},
                  {"warnings", c.quality.warnings},
                  {"coverage", c.quality.coverage},
                  {"condition", c.quality.condition}};
  if (!file.input_digest.empty()) j["input_digest"] = file.input_digest;
  j["software"] = "tensorcal " TENSORCAL_VERSION;
  return j.dump(2) + "\n";
}

namespace {

// The text as JSON, or why not, naming the file.
Result<json> ParseJsonText(const std::string& text, const std::string& name) {
  try {
    return json::parse(text);
  } catch (const json::parse_error& e) {
    return Error(name + ": not valid JSON: " + e.what());
  }
}

// Sensor n's object (n 0-based) into out; *temperature gets the model's common
// members. Throws json's exceptions on malformed members, as the caller expects.
Status SensorFromJson(const json& s, int n, bool first_has_temperature,
                      const std::string& name, calib::SensorCalibration* out,
                      std::optional<calib::TemperatureModel>* temperature) {
  const int id = s.at("id").get<int>();
  if (id != n + 1) {
    return Error(name + ": sensors[" + std::to_string(n) + "] has id " +
                 std::to_string(id) + ", expected " + std::to_string(n + 1));
  }
  double p[kSensorParams];
  for (int k = 0; k < kSensorParams; ++k) {
    if (!s.contains(ParamKey(k))) {
      return Error(name + ": sensor " + std::to_string(id) + " lacks '" + ParamKey(k) +
                   "'");
    }
    p[k] = FromFile(k, s.at(ParamKey(k)).get<double>());
  }
  out->id = id;
  out->params = calib::SensorParams::FromArray(p);
  if (!(out->params.c.minCoeff() > 0)) {
    return Error(name + ": sensor " + std::to_string(id) +
                 " has a non-positive scale factor");
  }
  if (s.contains("stddev")) {
    std::array<double, kSensorParams> sd{};
    for (int k = 0; k < kSensorParams; ++k) {
      sd[k] = FromFile(k, s["stddev"].value(ParamKey(k), 0.0));
    }
    out->stddev = sd;
  }
  if (s.contains("noise_nT")) out->noise_nT = s["noise_nT"].get<double>();
  if (s.contains("temperature") != first_has_temperature) {
    return Error(name + ": sensor " + std::to_string(id) +
                 (s.contains("temperature") ? " has" : " lacks") +
                 " a 'temperature' object, unlike sensor 1");
  }
  if (s.contains("temperature")) {
    TemperatureFromJson(s["temperature"], n, out, temperature);
  }
  return Status::Ok();
}

calib::ReferenceCalibration ReferenceFromJson(const json& r) {
  double p[kSensorParams] = {};
  for (int k = 0; k < 9; ++k) p[k] = FromFile(k, r.at(ParamKey(k)).get<double>());
  calib::ReferenceCalibration ref;
  ref.params = calib::SensorParams::FromArray(p);
  if (r.contains("stddev")) {
    std::array<double, 9> sd{};
    for (int k = 0; k < 9; ++k) sd[k] = FromFile(k, r["stddev"].value(ParamKey(k), 0.0));
    ref.stddev = sd;
  }
  return ref;
}

calib::FitSummary FitFromJson(const json& fit) {
  calib::FitSummary f;
  if (fit.contains("tmi_rmse_nT")) {
    f.tmi_rmse_nT = fit["tmi_rmse_nT"].get<std::array<double, 4>>();
  }
  if (fit.contains("tensor_rmse_nT_per_m")) {
    for (int k = 0; k < 6; ++k) {
      f.tensor_rmse_nT_per_m[k] =
          fit["tensor_rmse_nT_per_m"].value(calib::kTensorNames[k], 0.0);
    }
  }
  f.converged = fit.value("converged", true);
  f.solve_ms = fit.value("solve_ms", 0.0);
  return f;
}

Result<CalibrationFile> CalibrationFromJson(const json& j, const std::string& name) {
  try {
    if (!j.is_object()) return Error(name + ": expected a JSON object");
    if (!j.contains("format")) return Error(name + ": no 'format' member");
    const std::string fmt = j.at("format").get<std::string>();
    if (fmt != kCalibrationFormat) {
      return Error(name + ": unknown format '" + fmt + "' (expected '" +
                   kCalibrationFormat + "')");
    }
    CalibrationFile f;
    calib::Calibration& c = f.cal;
    const std::string method = j.at("method").get<std::string>();
    const auto m = calib::ParseMethod(method);
    if (!m) return Error(name + ": unknown method '" + method + "'");
    c.method = *m;
    f.created = j.value("created", "");
    c.layout = j.value("layout", "planar-cross");
    if (c.layout != "planar-cross") {
      return Error(name + ": layout '" + c.layout + "' is not supported");
    }
    c.baseline_m = j.at("baseline_m").get<double>();
    if (!(c.baseline_m > 0)) return Error(name + ": baseline_m must be > 0");
    c.postures = j.value("postures", 0);
    const json& sensors = j.at("sensors");
    if (!sensors.is_array() || sensors.size() != calib::kSensors) {
      return Error(name + ": 'sensors' must be an array of 4 objects");
    }
    for (int n = 0; n < calib::kSensors; ++n) {
      if (Status st = SensorFromJson(sensors[n], n, sensors[0].contains("temperature"),
                                     name, &c.sensors[n], &c.temperature);
          !st) {
        return Error(st.error());
      }
    }
    if (j.contains("site")) c.site = SiteFromJson(j["site"]);
    if (j.contains("reference")) c.reference = ReferenceFromJson(j["reference"]);
    if (j.contains("fit")) c.fit = FitFromJson(j["fit"]);
    if (j.contains("outliers")) c.outliers = j["outliers"].get<std::vector<int>>();
    if (j.contains("quality")) {
      const json& q = j["quality"];
      c.quality.pass = q.value("verdict", "fail") == "pass";
      c.quality.reasons = q.value("reasons", std::vector<std::string>{});
      c.quality.warnings = q.value("warnings", std::vector<std::string>{});
      c.quality.coverage = q.value("coverage", 0.0);
      c.quality.condition = q.value("condition", 0.0);
    }
    f.input_digest = j.value("input_digest", "");
    return f;
  } catch (const std::exception& e) {  // json's, and the readers' invalid_argument
    return Error(name + ": malformed calibration: " + e.what());
  }
}

}  // namespace

Result<CalibrationFile> ParseCalibrationJson(const std::string& text,
                                             const std::string& name) {
  Result<json> j = ParseJsonText(text, name);
  if (!j) return Error(j.error());
  return CalibrationFromJson(*j, name);
}

Result<CalibrationFile> ReadCalibrationJson(const std::string& path) {
  Result<std::string> text = ReadFile(path);
  if (!text) return Error(text.error());
  return ParseCalibrationJson(*text, path);
}

Result<LabTemperature> ParseTemperatureModelJson(const std::string& text,
                                                 const std::string& name) {
  Result<json> parsed = ParseJsonText(text, name);
  if (!parsed) return Error(parsed.error());
  const json& j = *parsed;
  try {
    const std::string fmt = j.is_object() ? j.value("format", "") : "";
    if (fmt == kCalibrationFormat) {
      Result<CalibrationFile> f = CalibrationFromJson(j, name);
      if (!f) return Error(f.error());
      if (!f->cal.temperature)
        return Error(name + ": the calibration has no temperature model");
      LabTemperature lab;
      for (int n = 0; n < calib::kSensors; ++n) lab[n] = f->cal.sensors[n].params.temp;
      return lab;
    }
    if (fmt != kTemperatureModelFormat) {
      return Error(name + ": format '" + fmt + "' is neither '" +
                   kTemperatureModelFormat + "' nor '" + kCalibrationFormat + "'");
    }
    const json& sensors = j.at("sensors");
    if (!sensors.is_array() || sensors.size() != calib::kSensors) {
      return Error(name + ": 'sensors' must be an array of 4 objects");
    }
    LabTemperature lab;
    for (int n = 0; n < calib::kSensors; ++n) {
      if (sensors[n].value("id", 0) != n + 1) {
        return Error(name + ": sensors[" + std::to_string(n) + "] must have id " +
                     std::to_string(n + 1));
      }
      lab[n] = CoeffsFromJson(sensors[n]);
      const calib::TemperatureCoeffs& t = lab[n];
      if (!t.scale_per_C.allFinite() || !t.bias_nT_per_C.allFinite()) {
        return Error(name + ": sensor " + std::to_string(n + 1) +
                     ": coefficients must be finite");
      }
    }
    return lab;
  } catch (const std::exception& e) {
    return Error(name + ": malformed temperature model: " + e.what());
  }
}

Result<LabTemperature> ReadTemperatureModelJson(const std::string& path) {
  Result<std::string> text = ReadFile(path);
  if (!text) return Error(text.error());
  return ParseTemperatureModelJson(*text, path);
}

const char* TemperatureSourceName(calib::TemperatureModel::Source s) {
  return SourceName(s);
}

}  // namespace tensorcal::formats
