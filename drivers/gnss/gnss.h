// The GNSS receiver (docs/protocols.md#gnss-receiver): one small interface for gpsd's TPV
// reports, a gpsd backend (libgps), a simulated survey pattern, and a capture played
// back.
//
//   GpsdOptions o;
//   o.server = "127.0.0.1:2947";
//   Result<std::unique_ptr<GnssSource>> g = OpenGpsd(o);   // reconnects by itself
//   std::vector<Tpv> got;
//   Status s = (*g)->Poll(200, &got);   // appends reports; an error names gpsd
//   (*g)->state();                      // "ok", "no_fix", "disconnected: …"
//
// A report holds what gpsd's TPV says, NaN where it says nothing: a first 3-D
// fix without a height has alt_m NaN, never 0.
//
// Threading: a GnssSource belongs to the thread that polls it.
#pragma once

#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "common/result.h"
#include "drivers/clock.h"
#include "sim/survey_world.h"

namespace tensorcal::drivers::gnss {

inline constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// One TPV ("time, position, velocity") report.
struct Tpv {
  int64_t utc_ns = 0;     // the fix's own time (UTC); 0 when the receiver gave none
  int mode = 0;           // 0 not seen, 1 no fix, 2 2-D, 3 3-D (gpsd's mode)
  double lat_deg = kNaN;  // WGS 84
  double lon_deg = kNaN;
  double alt_m = kNaN;      // above mean sea level (altMSL), else altHAE
  double eph_m = kNaN;      // horizontal error estimate
  double epv_m = kNaN;      // vertical error estimate
  double speed_m_s = kNaN;  // over ground
  double track_deg = kNaN;  // course over ground, from true north
  int satellites = -1;      // used in the solution (-1: not known)
  Timestamp at;             // when the report arrived
};

// What STATUS says of the receiver.
enum class GnssState { kOk, kNoFix, kDisconnected };

struct GnssCounters {
  uint64_t reports = 0;     // TPV reports read
  uint64_t no_fix = 0;      // of which without a fix (mode < 2)
  uint64_t reconnects = 0;  // connections to the server after the first
};

class GnssSource {
 public:
  virtual ~GnssSource() = default;
  // Waits up to timeout_ms and appends every TPV report that arrived. An error
  // (the server went away, a reconnection failed) names the source; the source
  // keeps trying, with backoff, on the next calls.
  virtual Status Poll(int timeout_ms, std::vector<Tpv>* out) = 0;
  virtual GnssState state() const = 0;
  // Why it is disconnected ("" when connected).
  virtual std::string why() const { return ""; }
  virtual const GnssCounters& counters() const = 0;
  // False for "none": frames then carry no position at all.
  virtual bool reports() const { return true; }
  // "gnss gpsd 127.0.0.1:2947": every error starts with it.
  virtual std::string name() const = 0;
  // The survey pattern a simulated receiver follows (nullptr for a real one),
  // so that a simulated card can see the ground along the same path.
  virtual const sim::SurveyPattern* survey() const { return nullptr; }
  // Its t = 0 on the monotonic clock (0 for a real one).
  virtual int64_t survey_start_mono_ns() const { return 0; }
};

struct GpsdOptions {
  std::string server = "127.0.0.1:2947";  // HOST:PORT of gpsd
  double reconnect_min_s = 0.25;          // first retry after a loss …
  double reconnect_max_s = 5;             // … doubling up to this
  // "" when server is HOST:PORT with a port 1..65535.
  bool IsValid(std::string* error) const;
};

// The simulated receiver follows the survey world's pattern (sim/survey_world.h),
// the same one the simulated card sees the ground from, reporting it at rate_hz.
struct SimGnssOptions : sim::SurveyPattern {
  double rate_hz = 5;                 // reports per second
  double eph_m = 0.02, epv_m = 0.04;  // what it says of its error (RTK-like)
  bool IsValid(std::string* error) const;
};

// The simulated receiver's report of the pattern at t_s seconds, a 3-D fix
// stamped utc_ns and arriving at `at` (the receiver, and record-sim --config).
Tpv SimFix(const SimGnssOptions& o, double t_s, int64_t utc_ns, const Timestamp& at);

// Where the pattern is t_s seconds after it started (pure, for tests and maps).
using sim::SurveyAt;
using sim::SurveyPoint;

// The backends (drivers/registry.cc opens them by name).
// gpsd: connects at once if it can; if gpsd is not there yet, the source is
// still made, disconnected, and retries.
Result<std::unique_ptr<GnssSource>> OpenGpsd(const GpsdOptions& options);
Result<std::unique_ptr<GnssSource>> MakeSimGnss(const SimGnssOptions& options);
// "none": a source that never reports (the daemon leaves frames without position).
std::unique_ptr<GnssSource> MakeNoGnss();

// "HOST:PORT" split; false when it is not (port 1..65535, host not empty).
bool SplitServer(const std::string& server, std::string* host, std::string* port);

}  // namespace tensorcal::drivers::gnss
