// PlanReload: what a reload reopens.
#include "daemon/reload_plan.h"

#include <string>

namespace tensorcal::daemon {
namespace {

// What must change for a reload to reopen a device.
std::string AdcKey(const Config& c) {
  return c.adc_driver + c.rig.ToJson() + std::to_string(c.adc.vid) + ":" +
         std::to_string(c.adc.pid) + c.adc.serial + std::to_string(c.adc.transfers) +
         c.replay_capture + std::to_string(c.sim_unplug_at_s);
}

std::string TmiKey(const Config& c) {
  const auto& t = c.tmi_serial;
  return c.tmi_driver + t.device + std::to_string(t.baud) + t.parity +
         std::to_string(static_cast<int>(t.parser.format)) + t.parser.regex +
         std::to_string(t.parser.min_quality) + c.tmi_modbus.endpoint +
         std::to_string(c.sim_tmi_garbage);
}

}  // namespace

ReloadPlan PlanReload(const Config& old, const Config& neu) {
  return {.reopen_adc = AdcKey(old) != AdcKey(neu),
          .reopen_tmi = TmiKey(old) != TmiKey(neu)};
}

}  // namespace tensorcal::daemon
