// A simulated magnetometer writing to a pty.
#include "drivers/tmi/sim_tmi.h"

#include <fcntl.h>
#include <termios.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <random>

namespace tensorcal::drivers::tmi {

bool SimTmiOptions::IsValid(std::string* error) const {
  if (!(rate_hz > 0 && rate_hz <= 1000)) {
    *error = "rate_hz must be within (0, 1000]";
    return false;
  }
  if (format == LineFormat::kRegex) {
    *error = "the simulated magnetometer writes gsm19 or g882 lines";
    return false;
  }
  return true;
}

std::string SimTmi::FormatLine(LineFormat f, double t_s, double field_nT, int quality) {
  char buf[64];
  if (f == LineFormat::kG882) {
    std::snprintf(buf, sizeof buf, "$%09.3f,%04d\r\n", field_nT, quality);
  } else {
    const double day = std::fmod(t_s, 86400.0);
    const int hh = static_cast<int>(day / 3600),
              mm = static_cast<int>(std::fmod(day, 3600) / 60);
    const double ss = std::fmod(day, 60.0);
    std::snprintf(buf, sizeof buf, "%02d%02d%04.1f  %8.2f %02d\r\n", hh, mm,
                  std::floor(ss * 10) / 10, field_nT, quality);
  }
  return buf;
}

Result<std::unique_ptr<SimTmi>> SimTmi::Create(const SimTmiOptions& o) {
  std::string why;
  if (!o.IsValid(&why)) return Error("sim-tmi: " + why);
  const int master = posix_openpt(O_RDWR | O_NOCTTY | O_CLOEXEC);
  if (master < 0 || grantpt(master) != 0 || unlockpt(master) != 0) {
    return Error(std::string("sim-tmi: cannot create a pty: ") + std::strerror(errno));
  }
  char name[128];
  if (ptsname_r(master, name, sizeof name) != 0) {
    close(master);
    return Error("sim-tmi: ptsname failed");
  }
  // Hold the slave open (raw) so the line discipline neither echoes nor hangs up
  // while the reader reconnects.
  const int slave = open(name, O_RDWR | O_NOCTTY | O_CLOEXEC);
  if (slave < 0) {
    close(master);
    return Error(std::string("sim-tmi: cannot open ") + name + ": " +
                 std::strerror(errno));
  }
  termios t{};
  tcgetattr(slave, &t);
  cfmakeraw(&t);
  tcsetattr(slave, TCSANOW, &t);
  return std::unique_ptr<SimTmi>(new SimTmi(o, master, slave, name));
}

SimTmi::~SimTmi() {
  Stop();
  close(slave_);
  close(master_);
}

void SimTmi::Start() {
  if (thread_.joinable()) return;
  {
    std::lock_guard<std::mutex> l(mu_);
    stop_ = false;
  }
  thread_ = std::thread([this] { Run(); });
}

void SimTmi::Stop() {
  {
    std::lock_guard<std::mutex> l(mu_);
    stop_ = true;
  }
  wake_.notify_all();
  if (thread_.joinable()) thread_.join();
}

void SimTmi::Run() {
  std::mt19937_64 rng(options_.seed);
  std::normal_distribution<double> noise(0, 1);
  std::uniform_real_distribution<double> uni(0, 1);
  const auto period = std::chrono::duration<double>(1.0 / options_.rate_hz);
  const auto start = std::chrono::steady_clock::now();
  const double wall0 = static_cast<double>(std::time(nullptr));
  for (uint64_t k = 0;; ++k) {
    {
      std::unique_lock<std::mutex> l(mu_);
      const auto due =
          start +
          std::chrono::duration_cast<std::chrono::steady_clock::duration>(period * k);
      if (wake_.wait_until(l, due, [this] { return stop_; })) break;
    }
    const double t = k / options_.rate_hz;
    if (uni(rng) < options_.dropout_fraction) continue;
    std::string line;
    if (uni(rng) < options_.garbage_fraction) {
      const int n = 5 + static_cast<int>(uni(rng) * 40);
      for (int j = 0; j < n; ++j) line += static_cast<char>(1 + uni(rng) * 254);
      for (char& c : line) {
        if (c == '\n' || c == '\r') c = '#';
      }
      line += "\r\n";
    } else {
      const bool low = uni(rng) < options_.low_quality_fraction;
      const int q =
          low ? 10 : (options_.format == LineFormat::kG882 ? 1000 : options_.quality);
      line = FormatLine(options_.format, wall0 + t,
                        options_.field(t) + options_.noise_nT * noise(rng), q);
      if (uni(rng) < options_.torn_fraction) line.resize(line.size() / 2);
    }
    if (write(master_, line.data(), line.size()) == static_cast<ssize_t>(line.size())) {
      ++written_;
    }
  }
}

namespace {

// Declared in this order so the serial source is closed before the simulator.
class SimTmiSource final : public TmiSource {
 public:
  SimTmiSource(std::unique_ptr<SimTmi> sim, std::unique_ptr<TmiSource> serial)
      : sim_(std::move(sim)), serial_(std::move(serial)) {}
  Status Poll(int timeout_ms, std::vector<TmiReading>* out) override {
    return serial_->Poll(timeout_ms, out);
  }
  const TmiCounters& counters() const override { return serial_->counters(); }
  std::string name() const override { return serial_->name(); }

 private:
  std::unique_ptr<SimTmi> sim_;
  std::unique_ptr<TmiSource> serial_;
};

}  // namespace

Result<std::unique_ptr<TmiSource>> OpenSimTmi(const SimTmiOptions& sim,
                                              const SerialOptions& serial) {
  Result<std::unique_ptr<SimTmi>> s = SimTmi::Create(sim);
  if (!s) return Error(s.error());
  (*s)->Start();
  SerialOptions o = serial;
  o.device = (*s)->slave_path();
  Result<std::unique_ptr<TmiSource>> t = OpenSerialTmi(o);
  if (!t) return Error(t.error());
  return std::unique_ptr<TmiSource>(new SimTmiSource(std::move(*s), std::move(*t)));
}

}  // namespace tensorcal::drivers::tmi
