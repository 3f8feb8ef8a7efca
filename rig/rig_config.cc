// The rig as the processing path sees it.
#include "rig/rig_config.h"

#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>

namespace tensorcal::rig {

bool TemperatureInputs::enabled() const {
  return std::any_of(channel.begin(), channel.end(), [](int c) { return c >= 0; });
}

// "" when the temperature channels are on the card, apart from the sensors'.
static std::string CheckTemperature(const RigConfig& r) {
  const TemperatureInputs& t = r.temperature;
  for (int c : t.channel) {
    if (c < 0) continue;
    if (c < r.first_channel || c > r.last_channel)
      return "temperature channel " + std::to_string(c) + " is outside the card's " +
             std::to_string(r.first_channel) + ".." + std::to_string(r.last_channel);
    if (std::find(r.channel_of.begin(), r.channel_of.end(), c) != r.channel_of.end())
      return "temperature channel " + std::to_string(c) + " carries a sensor axis";
  }
  for (int n = 0; n < 4; ++n) {
    if (!std::isfinite(t.c_per_v[n]) || !std::isfinite(t.offset_C[n]))
      return "temperature scale and offset must be finite numbers";
  }
  if (!(t.smooth_s >= 0) || !(t.margin_C >= 0) || !(t.max_predicted_error_nT >= 0))
    return "temperature smooth_s, margin_C and max_predicted_error_nT must be >= 0";
  return "";
}

bool RigConfig::TemperatureIsValid(std::string* error) const {
  *error = CheckTemperature(*this);
  return error->empty();
}

bool RigConfig::IsValid(std::string* error) const {
  if (first_channel < 0 || last_channel > 15 || first_channel > last_channel) {
    *error = "adc channels must be a range within 0..15";
    return false;
  }
  for (int c : channel_of) {
    if (c < first_channel || c > last_channel) {
      *error = "channel_of names channel " + std::to_string(c) + ", outside the card's " +
               std::to_string(first_channel) + ".." + std::to_string(last_channel);
      return false;
    }
  }
  for (double s : nt_per_v) {
    if (!(s > 0)) {
      *error = "nt_per_v must be > 0 for every channel";
      return false;
    }
  }
  if (!(range_v == 10 || range_v == 5 || range_v == 2.5)) {
    *error = "range_v must be 10, 5 or 2.5";
    return false;
  }
  if (rate_hz == 0 || !(baseline_m > 0)) {
    *error = "rate_hz and baseline_m must be > 0";
    return false;
  }
  return TemperatureIsValid(error);
}

std::string RigConfig::ToJson() const {
  nlohmann::ordered_json j;
  j["first_channel"] = first_channel;
  j["last_channel"] = last_channel;
  j["range_v"] = range_v;
  j["rate_hz"] = rate_hz;
  j["channel_of"] = channel_of;
  j["nt_per_v"] = nt_per_v;
  j["baseline_m"] = baseline_m;
  if (height_m) j["height_m"] = *height_m;  // an added member: old readers ignore it
  if (temperature.enabled()) {              // an added member: old readers ignore it
    const TemperatureInputs& t = temperature;
    j["temperature"] = {
        {"channel", t.channel},   {"c_per_v", t.c_per_v},
        {"offset_C", t.offset_C}, {"smooth_s", t.smooth_s},
        {"margin_C", t.margin_C}, {"max_predicted_error_nT", t.max_predicted_error_nT}};
  }
  return j.dump();
}

Result<RigConfig> RigConfig::FromJson(const std::string& json, const std::string& name) {
  try {
    const nlohmann::json j = nlohmann::json::parse(json);
    const nlohmann::json& r = j.contains("rig") ? j["rig"] : j;
    RigConfig c;
    c.first_channel = r.at("first_channel").get<int>();
    c.last_channel = r.at("last_channel").get<int>();
    c.range_v = r.at("range_v").get<double>();
    c.rate_hz = r.at("rate_hz").get<unsigned>();
    c.channel_of = r.at("channel_of").get<std::array<int, 12>>();
    c.nt_per_v = r.at("nt_per_v").get<std::array<double, 16>>();
    c.baseline_m = r.at("baseline_m").get<double>();
    if (r.contains("height_m")) c.height_m = r["height_m"].get<double>();
    if (r.contains("temperature")) {  // older captures have none
      const nlohmann::json& t = r["temperature"];
      c.temperature.channel = t.at("channel").get<std::array<int, 4>>();
      c.temperature.c_per_v = t.at("c_per_v").get<std::array<double, 4>>();
      c.temperature.offset_C = t.at("offset_C").get<std::array<double, 4>>();
      c.temperature.smooth_s = t.at("smooth_s").get<double>();
      c.temperature.margin_C = t.at("margin_C").get<double>();
      // Captures from before the predicted error have the default limit.
      c.temperature.max_predicted_error_nT = t.value("max_predicted_error_nT", 0.5);
    }
    std::string why;
    if (!c.IsValid(&why)) return Error(name + ": rig: " + why);
    return c;
  } catch (const nlohmann::json::exception& e) {
    return Error(name + ": the rig description is malformed: " + e.what());
  }
}

}  // namespace tensorcal::rig
