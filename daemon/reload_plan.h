// PlanReload: what a SIGHUP must reopen, from the running config and the new
// one. The only place that decides; the config's key table (R2) replaces its
// body with an equality per device section.
#pragma once

#include "daemon/config.h"

namespace tensorcal::daemon {

struct ReloadPlan {
  bool reopen_adc = false;  // the card, the rig (channel map, rate), its simulator
  bool reopen_tmi = false;  // the magnetometer and its parser
};

ReloadPlan PlanReload(const Config& old, const Config& neu);

}  // namespace tensorcal::daemon
