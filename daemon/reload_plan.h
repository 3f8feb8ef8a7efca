// PlanReload: what a SIGHUP changes, from the running config and the new one. The
// only place that decides; the key table (daemon/config.cc) says per key whether
// it is live, reopens its device, waits for the next session or needs a restart.
#pragma once

#include <vector>

#include "daemon/config.h"

namespace tensorcal::daemon {

struct ReloadPlan {
  std::vector<KeyChange> changes;  // every key that differs, in table order
  bool reopen_adc = false;         // the card, the rig (channel map, rate), its simulator
  bool reopen_tmi = false;         // the magnetometer and its parser
  bool reopen_gnss = false;        // the receiver and the position track
  bool restart_targets = false;    // the live target chain, with its new options
};

ReloadPlan PlanReload(const Config& running, const Config& next);

// One log line per change: what the reload did with it (a warning for the keys
// that need a restart, so none is ignored without a word).
void LogReload(const ReloadPlan& plan);

// Takes next's live and next-session keys into *running (the reopened sections
// are taken by the device set, the restart-only keys keep their running value).
void TakeReloadedKeys(const ReloadPlan& plan, const Config& next, Config* running);

}  // namespace tensorcal::daemon
