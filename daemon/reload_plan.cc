// PlanReload: what a reload changes, key by key.
#include "daemon/reload_plan.h"

#include <spdlog/spdlog.h>

namespace tensorcal::daemon {

ReloadPlan PlanReload(const Config& running, const Config& next) {
  ReloadPlan p;
  p.changes = DiffConfigs(running, next);
  p.reopen_adc = Reopens(p.changes, "adc");
  p.reopen_tmi = Reopens(p.changes, "tmi");
  p.reopen_gnss = Reopens(p.changes, "gnss");
  p.restart_targets = Reopens(p.changes, "targets");
  return p;
}

void LogReload(const ReloadPlan& plan) {
  for (const KeyChange& c : plan.changes) {
    using formats::Reload;
    const char* what = c.reload == Reload::kLive     ? "in effect now"
                       : c.reload == Reload::kReopen ? "its device is reopened"
                       : c.reload == Reload::kNextSession
                           ? "in effect from the next session"
                           : "needs a restart; the running value stays";
    if (c.needs_restart)
      spdlog::warn("reload: {}: {} -> {}: {}", c.key, c.from, c.to, what);
    else
      spdlog::info("reload: {}: {} -> {}: {}", c.key, c.from, c.to, what);
  }
}

void TakeReloadedKeys(const ReloadPlan& plan, const Config& next, Config* running) {
  for (const KeyChange& c : plan.changes) {
    if (c.needs_restart || c.reload == formats::Reload::kReopen) continue;
    if (const formats::Key<Config>* k = ConfigKeys().Find(c.key))
      k->set(running, k->get(next));
  }
}

}  // namespace tensorcal::daemon
