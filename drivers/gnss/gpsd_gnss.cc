// The gpsd backend: a libgps client of gpsd's JSON watch stream, reading TPV
// (and SKY, for the satellites used). When gpsd goes away the source closes the
// connection, says why, and reconnects with a doubling backoff.
#include <gps.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstring>
#include <string_view>
#include <thread>

#include "drivers/gnss/gnss.h"

#if GPSD_API_MAJOR_VERSION < 7
#error "libgps too old: needs gps_read(gps, message, len) (gpsd 3.18, API 7)"
#endif

namespace tensorcal::drivers::gnss {
namespace {

int64_t TimeNs(const gps_fix_t& f) {
#if GPSD_API_MAJOR_VERSION >= 9
  return int64_t{f.time.tv_sec} * 1'000'000'000 + f.time.tv_nsec;
#else
  return std::isfinite(f.time) ? static_cast<int64_t>(f.time * 1e9) : 0;
#endif
}

// Height above mean sea level when gpsd gives it, else above the ellipsoid.
double Altitude(const gps_fix_t& f) {
#if GPSD_API_MAJOR_VERSION >= 9
  return std::isfinite(f.altMSL) ? f.altMSL : f.altHAE;
#else
  return f.altitude;
#endif
}

class GpsdGnss final : public GnssSource {
 public:
  GpsdGnss(GpsdOptions o, std::string host, std::string port)
      : o_(std::move(o)), host_(std::move(host)), port_(std::move(port)) {}
  ~GpsdGnss() override { Close(); }

  Status Poll(int timeout_ms, std::vector<Tpv>* out) override {
    if (!open_) return Reconnect(timeout_ms);
    if (!gps_waiting(&gd_, timeout_ms * 1000)) return Status::Ok();
    // What libgps holds already, a bounded number of messages per call.
    for (int k = 0; k < 64; ++k) {
      if (k > 0 && !gps_waiting(&gd_, 0)) break;
      const int n = gps_read(&gd_, message_, sizeof message_ - 1);
      if (n < 0) return Lose("the connection was closed");
      if (n == 0) break;
      Take(std::string_view(message_, std::strlen(message_)), out);
    }
    return Status::Ok();
  }
  GnssState state() const override {
    if (!open_) return GnssState::kDisconnected;
    return fixed_ ? GnssState::kOk : GnssState::kNoFix;
  }
  std::string why() const override { return open_ ? "" : why_; }
  const GnssCounters& counters() const override { return counters_; }
  std::string name() const override { return "gnss gpsd " + o_.server; }

  // The first connection, at open; false leaves it to Poll.
  void Connect() {
    errno = 0;
    if (gps_open(host_.c_str(), port_.c_str(), &gd_) != 0) {
      why_ = std::string("cannot connect: ") + gps_errstr(errno);
      return;
    }
    open_ = true;
    if (gps_stream(&gd_, WATCH_ENABLE | WATCH_JSON, nullptr) < 0) {
      Close();
      why_ = "gpsd refused the watch";
      return;
    }
    why_.clear();
    backoff_s_ = o_.reconnect_min_s;
    ever_connected_ = true;
  }

 private:
  void Close() {
    if (open_) gps_close(&gd_);
    open_ = false;
    fixed_ = false;
  }

  Status Lose(const std::string& why) {
    Close();
    why_ = why;
    retry_at_ = std::chrono::steady_clock::now();  // at once, then backoff
    backoff_s_ = o_.reconnect_min_s;
    return Error(name() + ": " + why + "; reconnecting");
  }

  // Waits (within timeout_ms) for the next attempt and makes it.
  Status Reconnect(int timeout_ms) {
    const auto now = std::chrono::steady_clock::now();
    const auto until = now + std::chrono::milliseconds(timeout_ms);
    if (retry_at_ > until) {
      std::this_thread::sleep_until(until);
      return Status::Ok();
    }
    std::this_thread::sleep_until(retry_at_);
    const bool before = ever_connected_;
    Connect();
    if (open_) {
      if (before) ++counters_.reconnects;  // not the first connection, made late
      return Status::Ok();
    }
    retry_at_ = std::chrono::steady_clock::now() +
                std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                    std::chrono::duration<double>(backoff_s_));
    backoff_s_ = std::min(o_.reconnect_max_s, backoff_s_ * 2);
    return Error(name() + ": " + why_);
  }

  void Take(std::string_view json, std::vector<Tpv>* out) {
    if (json.find("\"class\":\"SKY\"") != std::string_view::npos) {
      if (gd_.satellites_used > 0) satellites_ = gd_.satellites_used;
      return;
    }
    if (json.find("\"class\":\"TPV\"") == std::string_view::npos) return;
    const gps_fix_t& f = gd_.fix;
    Tpv t;
    t.at = Timestamp::Now();
    t.utc_ns = TimeNs(f);
    t.mode = f.mode;
    if (f.mode >= MODE_2D) {
      t.lat_deg = f.latitude;
      t.lon_deg = f.longitude;
    }
    if (f.mode >= MODE_3D) t.alt_m = Altitude(f);
    t.eph_m = f.eph;
    t.epv_m = f.epv;
    t.speed_m_s = f.speed;
    t.track_deg = f.track;
    t.satellites = satellites_;
    fixed_ = t.mode >= MODE_2D;
    ++counters_.reports;
    if (!fixed_) ++counters_.no_fix;
    out->push_back(t);
  }

  GpsdOptions o_;
  std::string host_, port_;
  gps_data_t gd_{};
  bool open_ = false, fixed_ = false, ever_connected_ = false;
  std::string why_ = "not connected yet";
  int satellites_ = -1;
  double backoff_s_ = 0.25;
  std::chrono::steady_clock::time_point retry_at_{};
  GnssCounters counters_;
  char message_[8192];
};

}  // namespace

Result<std::unique_ptr<GnssSource>> OpenGpsd(const GpsdOptions& options) {
  std::string why, host, port;
  if (!options.IsValid(&why) || !SplitServer(options.server, &host, &port))
    return Error("gnss gpsd " + options.server + ": " + why);
  auto g = std::make_unique<GpsdGnss>(options, host, port);
  g->Connect();  // when gpsd is not there yet, Poll retries
  return std::unique_ptr<GnssSource>(std::move(g));
}

}  // namespace tensorcal::drivers::gnss
