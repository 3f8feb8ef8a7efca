// The system clock's synchronisation, from the kernel's NTP state.
#include "daemon/time_status.h"

#include <cerrno>
#include <cstdio>
#include <cstring>

namespace tensorcal::daemon {

rig::ClockReport ClockFromTimex(int state, const timex& tx) {
  rig::ClockReport c;
  // STA_UNSYNC is the discipline's own word; TIME_ERROR says the same (and also
  // covers a clock that was never disciplined since boot).
  c.synchronised = state != TIME_ERROR && !(tx.status & STA_UNSYNC);
  c.offset_s = static_cast<double>(tx.offset) * ((tx.status & STA_NANO) ? 1e-9 : 1e-6);
  c.est_error_s = static_cast<double>(tx.esterror) * 1e-6;  // always microseconds
  c.max_error_s = static_cast<double>(tx.maxerror) * 1e-6;
  if (!c.synchronised) {
    char b[200];
    std::snprintf(b, sizeof b,
                  "the system clock is not synchronised (no NTP, chrony or PPS "
                  "discipline; the kernel's maximum error is %.3f s): TENSOR times "
                  "and GNSS interpolation rest on it",
                  c.max_error_s);
    c.warning = b;
  }
  return c;
}

rig::ClockReport ReadClockStatus() {
  timex tx{};
  tx.modes = 0;  // read only
  errno = 0;
  const int state = ntp_adjtime(&tx);
  if (state < 0) {
    rig::ClockReport c;
    c.warning = std::string("cannot read the clock's state (ntp_adjtime): ") +
                std::strerror(errno);
    return c;
  }
  return ClockFromTimex(state, tx);
}

}  // namespace tensorcal::daemon
