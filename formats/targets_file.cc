// The targets file: GeoJSON (RFC 7946) and CSV.
#include "formats/targets_file.h"

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "formats/atomic_file.h"
#include "formats/stream_json.h"

namespace tensorcal::formats {
namespace {

// Numbers with the digits a target's figures have, so a file reads at a glance:
// positions to 1e-8° (1 mm), depths to 1 mm, σ to 0.1 mm, moments to 1e-4 A·m².
// Dividing by the power of ten (not multiplying by its inverse) gives the double
// nearest the decimal, which prints as that decimal.
double Round(double v, double step) {
  const double per = std::round(1 / step);
  return std::round(v * per) / per;
}

nlohmann::ordered_json Properties(const TargetRecord& r) {
  const locate::Target& t = r.target;
  nlohmann::ordered_json p;
  p["id"] = t.id;
  p["time"] = IsoTime(t.utc_ns);
  p["depth_m"] = Round(t.depth_m(), 1e-3);
  // The magnitude is that of the published components, so a file written from
  // TARGET lines (the daemon's) and one from the chain (the replay's) agree.
  const calib::Vec3 m(Round(t.moment_enu.x(), 1e-4), Round(t.moment_enu.y(), 1e-4),
                      Round(t.moment_enu.z(), 1e-4));
  p["moment_Am2"] = {m.x(), m.y(), m.z()};
  p["sigma_east_m"] = Round(t.sigma_enu.x(), 1e-4);
  p["sigma_north_m"] = Round(t.sigma_enu.y(), 1e-4);
  p["sigma_depth_m"] = Round(t.sigma_enu.z(), 1e-4);
  p["snr"] = Round(t.snr, 1e-2);
  p["dipolarity"] = Round(t.dipolarity, 1e-3);
  p["calibration"] = r.calibration;
  // Added members beyond the required ones (readers ignore what they do not know).
  p["moment_magnitude_Am2"] = Round(m.norm(), 1e-4);
  p["sigma_moment_Am2"] = {Round(t.sigma_moment.x(), 1e-4),
                           Round(t.sigma_moment.y(), 1e-4),
                           Round(t.sigma_moment.z(), 1e-4)};
  p["frames"] = t.frames_used;
  p["passes"] = t.passes;
  return p;
}

// A feature's or a TARGET line's properties back; throws nlohmann's exceptions.
TargetRecord FromProperties(const nlohmann::json& p) {
  TargetRecord r;
  r.target.id = p.at("id").get<int>();
  r.target.utc_ns = ParseIsoTime(p.at("time").get<std::string>()).value_or(0);
  r.target.position_enu.z() = -p.at("depth_m").get<double>();
  for (int a = 0; a < 3; ++a)
    r.target.moment_enu[a] = p.at("moment_Am2").at(a).get<double>();
  r.target.sigma_enu =
      calib::Vec3(p.at("sigma_east_m").get<double>(), p.at("sigma_north_m").get<double>(),
                  p.at("sigma_depth_m").get<double>());
  r.target.snr = p.at("snr").get<double>();
  r.target.dipolarity = p.at("dipolarity").get<double>();
  r.calibration = p.value("calibration", "");
  if (p.contains("sigma_moment_Am2"))
    for (int a = 0; a < 3; ++a)
      r.target.sigma_moment[a] = p["sigma_moment_Am2"].at(a).get<double>();
  r.target.frames_used = p.value("frames", size_t{0});
  r.target.passes = p.value("passes", 1);
  return r;
}

}  // namespace

std::string TargetPropertiesJson(const TargetRecord& r) { return Properties(r).dump(); }

Result<TargetRecord> TargetFromJson(const std::string& properties_json, double lat_deg,
                                    double lon_deg) {
  const nlohmann::json j = nlohmann::json::parse(properties_json, nullptr, false);
  if (!j.is_object()) return Error("a target: not a JSON object");
  try {
    TargetRecord r = FromProperties(j);
    r.lat_deg = lat_deg;
    r.lon_deg = lon_deg;
    return r;
  } catch (const nlohmann::json::exception& e) {
    return Error(std::string("a target: ") + e.what());
  }
}

Result<TargetRecord> TargetFromLine(std::string_view line_json) {
  const nlohmann::json j = nlohmann::json::parse(line_json, nullptr, false);
  if (!j.is_object() || j.value("class", "") != "TARGET")
    return Error("not a TARGET line: " + std::string(line_json.substr(0, 60)));
  try {
    TargetRecord r = FromProperties(j);
    r.lat_deg = j.at("lat").get<double>();
    r.lon_deg = j.at("lon").get<double>();
    return r;
  } catch (const nlohmann::json::exception& e) {
    return Error(std::string("a TARGET line: ") + e.what());
  }
}

std::string TargetsGeoJson(const std::vector<TargetRecord>& targets) {
  nlohmann::ordered_json fc;
  fc["type"] = "FeatureCollection";
  fc["features"] = nlohmann::ordered_json::array();
  for (const TargetRecord& r : targets) {
    nlohmann::ordered_json f;
    f["type"] = "Feature";
    f["id"] = r.target.id;
    f["geometry"] = {{"type", "Point"},
                     {"coordinates", {Round(r.lon_deg, 1e-8), Round(r.lat_deg, 1e-8)}}};
    f["properties"] = Properties(r);
    fc["features"].push_back(std::move(f));
  }
  return fc.dump(1) + "\n";
}

std::string TargetsCsv(const std::vector<TargetRecord>& targets) {
  std::string out =
      "id,time,lat,lon,depth_m,moment_east_Am2,moment_north_Am2,moment_up_Am2,"
      "sigma_east_m,sigma_north_m,sigma_depth_m,snr,dipolarity,calibration,"
      "moment_magnitude_Am2,frames,passes\n";
  std::ostringstream s;
  s.precision(10);
  for (const TargetRecord& r : targets) {
    const nlohmann::ordered_json p = Properties(r);
    s << r.target.id << ',' << p["time"].get<std::string>() << ','
      << Round(r.lat_deg, 1e-8) << ',' << Round(r.lon_deg, 1e-8) << ',' << p["depth_m"]
      << ',' << p["moment_Am2"][0] << ',' << p["moment_Am2"][1] << ','
      << p["moment_Am2"][2] << ',' << p["sigma_east_m"] << ',' << p["sigma_north_m"]
      << ',' << p["sigma_depth_m"] << ',' << p["snr"] << ',' << p["dipolarity"] << ','
      << r.calibration << ',' << p["moment_magnitude_Am2"] << ',' << r.target.frames_used
      << ',' << r.target.passes << '\n';
  }
  return out + s.str();
}

Status WriteTargetsFile(const std::string& path, const std::vector<TargetRecord>& targets,
                        TargetsFormat format) {
  return WriteFileAtomic(path, format == TargetsFormat::kGeoJson ? TargetsGeoJson(targets)
                                                                 : TargetsCsv(targets));
}

Result<std::vector<TargetRecord>> ReadTargetsGeoJson(const std::string& path) {
  std::ifstream in(path);
  if (!in) return Error(path + ": cannot open");
  const nlohmann::json j = nlohmann::json::parse(in, nullptr, false);
  if (!j.is_object() || j.value("type", "") != "FeatureCollection" ||
      !j.contains("features") || !j["features"].is_array())
    return Error(path + ": not a GeoJSON FeatureCollection");
  std::vector<TargetRecord> out;
  for (size_t k = 0; k < j["features"].size(); ++k) {
    try {
      const nlohmann::json& f = j["features"][k];
      TargetRecord r = FromProperties(f.at("properties"));
      r.lon_deg = f.at("geometry").at("coordinates").at(0).get<double>();
      r.lat_deg = f.at("geometry").at("coordinates").at(1).get<double>();
      out.push_back(std::move(r));
    } catch (const nlohmann::json::exception& e) {
      return Error(path + ": feature " + std::to_string(k + 1) + ": " + e.what());
    }
  }
  return out;
}

}  // namespace tensorcal::formats
