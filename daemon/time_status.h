// The system clock's synchronisation as the kernel states it (ntp_adjtime, read
// only): whether chrony, ntpd or a PPS discipline keeps it synchronised, and
// the kernel's estimated and maximum error. Every TENSOR time is the system
// clock's (docs/timing.md), so this is what the times are worth.
//
//   rig::ClockReport c = ReadClockStatus();   // c.synchronised, c.est_error_s
//   if (!c.warning.empty()) spdlog::warn("{}", c.warning);
//
// Threading: any thread; it only reads.
#pragma once

#include <sys/timex.h>

#include "rig/lines.h"

namespace tensorcal::daemon {

// From what ntp_adjtime returned (its state and the timex it filled): pure.
rig::ClockReport ClockFromTimex(int state, const timex& tx);
// The clock now. An error of ntp_adjtime itself is reported as unsynchronised,
// with why in the warning.
rig::ClockReport ReadClockStatus();

}  // namespace tensorcal::daemon
