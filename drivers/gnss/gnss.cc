// What every GNSS backend shares: option checks, the survey pattern, "none".
#include "drivers/gnss/gnss.h"

#include <chrono>
#include <thread>

namespace tensorcal::drivers::gnss {
namespace {

constexpr double kEarthRadiusM = 6371008.8;  // mean radius: metres to degrees
constexpr double kDeg = M_PI / 180;

// "none": never a report, never an error.
class NoGnss final : public GnssSource {
 public:
  Status Poll(int timeout_ms, std::vector<Tpv>*) override {
    std::this_thread::sleep_for(std::chrono::milliseconds(timeout_ms));
    return Status::Ok();
  }
  GnssState state() const override { return GnssState::kNoFix; }
  const GnssCounters& counters() const override { return counters_; }
  bool reports() const override { return false; }
  std::string name() const override { return "gnss none"; }

 private:
  GnssCounters counters_;
};

}  // namespace

bool SplitServer(const std::string& server, std::string* host, std::string* port) {
  const size_t colon = server.rfind(':');
  if (colon == std::string::npos || colon == 0 || colon + 1 == server.size())
    return false;
  const std::string p = server.substr(colon + 1);
  if (p.size() > 5 || p.find_first_not_of("0123456789") != std::string::npos)
    return false;
  const long n = std::stol(p);
  if (n < 1 || n > 65535) return false;
  *host = server.substr(0, colon);
  if (host->size() > 2 && host->front() == '[' && host->back() == ']')
    *host = host->substr(1, host->size() - 2);  // [::1]:2947
  *port = p;
  return true;
}

bool GpsdOptions::IsValid(std::string* error) const {
  std::string h, p;
  if (!SplitServer(server, &h, &p)) {
    *error = "server: expected HOST:PORT with a port 1..65535, e.g. 127.0.0.1:2947";
    return false;
  }
  if (!(reconnect_min_s > 0) || !(reconnect_max_s >= reconnect_min_s)) {
    *error = "reconnect: expected 0 < min ≤ max";
    return false;
  }
  return true;
}

bool SimGnssOptions::IsValid(std::string* error) const {
  if (!(std::abs(origin_lat_deg) <= 89) || !(std::abs(origin_lon_deg) <= 180)) {
    *error = "origin: latitude within ±89°, longitude within ±180°";
  } else if (!(speed_m_s > 0) || !(line_length_m > 0) || !(line_spacing_m > 0)) {
    *error = "speed_m_s, line_length_m and line_spacing_m must be > 0";
  } else if (!(rate_hz > 0 && rate_hz <= 100)) {
    *error = "rate_hz: expected 0 < rate ≤ 100";
  } else {
    return true;
  }
  return false;
}

SurveyPoint SurveyAt(const SimGnssOptions& o, double t_s) {
  const double L = o.line_length_m, S = o.line_spacing_m;
  const double d = std::max(0.0, t_s) * o.speed_m_s;
  const double i = std::floor(d / (L + S));
  const double r = d - i * (L + S);
  const bool back = std::fmod(i, 2.0) == 1.0;
  double along, across, track;
  if (r < L) {  // on line i
    along = back ? L - r : r;
    across = i * S;
    track = o.heading_deg + (back ? 180 : 0);
  } else {  // stepping over to line i + 1
    along = back ? 0 : L;
    across = i * S + (r - L);
    track = o.heading_deg + 90;
  }
  const double h = o.heading_deg * kDeg;
  const double east = along * std::sin(h) + across * std::cos(h);
  const double north = along * std::cos(h) - across * std::sin(h);
  SurveyPoint p;
  p.lat_deg = o.origin_lat_deg + north / kEarthRadiusM / kDeg;
  p.lon_deg = o.origin_lon_deg +
              east / (kEarthRadiusM * std::cos(o.origin_lat_deg * kDeg)) / kDeg;
  p.track_deg = std::fmod(track + 360, 360);
  return p;
}

std::unique_ptr<GnssSource> MakeNoGnss() { return std::make_unique<NoGnss>(); }

}  // namespace tensorcal::drivers::gnss
