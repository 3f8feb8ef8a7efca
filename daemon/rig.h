// The rig configuration now lives in rig/rig_config.h; this name stays for the
// daemon's config (daemon/config.h), which refers to daemon::RigConfig.
#pragma once

#include "rig/rig_config.h"

namespace tensorcal::daemon {
using rig::RigConfig;
}  // namespace tensorcal::daemon
