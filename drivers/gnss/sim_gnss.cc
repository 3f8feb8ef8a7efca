// The simulated receiver: the survey pattern of SurveyAt, reported at rate_hz
// with the system clock's UTC as the fix's time (a receiver and a clock that
// agree exactly), so the daemon's frames fall between two reports.
#include <chrono>
#include <thread>

#include "drivers/gnss/gnss.h"

namespace tensorcal::drivers::gnss {
namespace {

class SimGnss final : public GnssSource {
 public:
  explicit SimGnss(const SimGnssOptions& o)
      : o_(o),
        start_(Timestamp::Now()),
        period_ns_(static_cast<int64_t>(1e9 / o.rate_hz)) {}

  Status Poll(int timeout_ms, std::vector<Tpv>* out) override {
    const int64_t until = Timestamp::Now().mono_ns + int64_t{timeout_ms} * 1'000'000;
    const int64_t due = start_.mono_ns + next_ * period_ns_;
    if (due > until) {
      std::this_thread::sleep_for(
          std::chrono::nanoseconds(until - Timestamp::Now().mono_ns));
      return Status::Ok();
    }
    const int64_t wait = due - Timestamp::Now().mono_ns;
    if (wait > 0) std::this_thread::sleep_for(std::chrono::nanoseconds(wait));
    // Every report that is due, the fix's time on the report grid.
    for (Timestamp now = Timestamp::Now();
         start_.mono_ns + next_ * period_ns_ <= now.mono_ns; ++next_) {
      const int64_t dt = next_ * period_ns_;
      out->push_back(Report(dt, now));
    }
    return Status::Ok();
  }
  GnssState state() const override { return GnssState::kOk; }
  const GnssCounters& counters() const override { return counters_; }
  std::string name() const override { return "gnss sim"; }
  const sim::SurveyPattern* survey() const override { return &o_; }
  int64_t survey_start_mono_ns() const override { return start_.mono_ns; }

 private:
  Tpv Report(int64_t dt_ns, const Timestamp& now) {
    ++counters_.reports;
    return SimFix(o_, dt_ns / 1e9, start_.utc_ns + dt_ns, now);
  }

  SimGnssOptions o_;
  Timestamp start_;
  int64_t period_ns_;
  int64_t next_ = 0;  // the next report's number
  GnssCounters counters_;
};

}  // namespace

Tpv SimFix(const SimGnssOptions& o, double t_s, int64_t utc_ns, const Timestamp& at) {
  const SurveyPoint p = SurveyAt(o, t_s);
  Tpv t;
  t.utc_ns = utc_ns;
  t.mode = 3;
  t.lat_deg = p.lat_deg;
  t.lon_deg = p.lon_deg;
  t.alt_m = o.alt_m;
  t.eph_m = o.eph_m;
  t.epv_m = o.epv_m;
  t.speed_m_s = p.moving ? o.speed_m_s : 0;  // standing: no course, no heading
  t.track_deg = p.track_deg;
  t.satellites = 12;
  t.at = at;
  return t;
}

Result<std::unique_ptr<GnssSource>> MakeSimGnss(const SimGnssOptions& options) {
  std::string why;
  if (!options.IsValid(&why)) return Error("gnss sim: " + why);
  return std::unique_ptr<GnssSource>(std::make_unique<SimGnss>(options));
}

}  // namespace tensorcal::drivers::gnss
