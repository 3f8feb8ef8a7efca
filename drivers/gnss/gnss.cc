// What every GNSS backend shares: option checks, the survey pattern, "none".
#include "drivers/gnss/gnss.h"

#include <chrono>
#include <thread>

namespace tensorcal::drivers::gnss {
namespace {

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

std::unique_ptr<GnssSource> MakeNoGnss() { return std::make_unique<NoGnss>(); }

}  // namespace tensorcal::drivers::gnss
