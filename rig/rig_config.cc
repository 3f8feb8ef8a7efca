// The rig as the processing path sees it.
#include "rig/rig_config.h"

#include <nlohmann/json.hpp>

namespace tensorcal::rig {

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
  return true;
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
    std::string why;
    if (!c.IsValid(&why)) return Error(name + ": rig: " + why);
    return c;
  } catch (const nlohmann::json::exception& e) {
    return Error(name + ": the rig description is malformed: " + e.what());
  }
}

}  // namespace tensorcal::rig
