// A real gpsd fed by gpsfake (Debian gpsd-clients), started by a test on a free
// loopback port, and the NMEA log it plays retimed to now, so the fixes are
// as fresh as a receiver's: for the tests of the gpsd backend and the daemon.
//
//   if (!testing::GpsFake::Available()) GTEST_SKIP() << testing::GpsFake::kMissing;
//   testing::GpsFake fake(testing::RetimeNmea(log, now_utc_ns, dir / "now.nmea"));
//   ASSERT_TRUE(fake.WaitListening(30));   // then gpsd is at 127.0.0.1:fake.port()
//   fake.Stop();                           // gpsd goes away
#pragma once

#include <fcntl.h>
#include <signal.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "tests/loopback_port.h"

namespace tensorcal::testing {

// One position of a log, as its GGA sentence gives it.
struct NmeaFix {
  double lat = 0, lon = 0;
};

inline std::vector<std::string> NmeaFields(const std::string& sentence) {
  std::vector<std::string> f;
  std::string body = sentence.substr(1, sentence.find('*') - 1);
  std::stringstream ss(body);
  for (std::string x; std::getline(ss, x, ',');) f.push_back(x);
  if (!body.empty() && body.back() == ',') f.push_back("");
  return f;
}

inline std::string NmeaSentence(const std::vector<std::string>& f) {
  std::string body;
  for (size_t k = 0; k < f.size(); ++k) body += (k ? "," : "") + f[k];
  unsigned c = 0;
  for (char ch : body) c ^= static_cast<unsigned char>(ch);
  char tail[8];
  std::snprintf(tail, sizeof tail, "*%02X", c);
  return "$" + body + tail;
}

// The GGA fixes of a log (quality > 0), in order.
inline std::vector<NmeaFix> GgaFixes(const std::filesystem::path& log) {
  std::vector<NmeaFix> out;
  std::ifstream in(log);
  for (std::string l; std::getline(in, l);) {
    if (l.rfind("$GPGGA", 0) != 0) continue;
    const std::vector<std::string> f = NmeaFields(l);
    if (f.size() < 7 || f[6] == "0" || f[2].empty()) continue;
    auto deg = [](const std::string& v, size_t d) {
      return std::stod(v.substr(0, d)) + std::stod(v.substr(d)) / 60;
    };
    out.push_back(
        {deg(f[2], 2) * (f[3] == "S" ? -1 : 1), deg(f[4], 3) * (f[5] == "W" ? -1 : 1)});
  }
  return out;
}

// Writes `log` to `out` with every GGA and RMC time moved so that the log's
// first time becomes start_utc_ns (rounded to 10 ms, as NMEA writes it).
inline std::filesystem::path RetimeNmea(const std::filesystem::path& log,
                                        int64_t start_utc_ns,
                                        const std::filesystem::path& out) {
  std::ifstream in(log);
  std::ofstream o(out);
  double first = -1;
  for (std::string l; std::getline(in, l);) {
    if (!l.empty() && l.back() == '\r') l.pop_back();
    std::vector<std::string> f = NmeaFields(l);
    if (f.size() < 2 || f[1].size() < 6) continue;
    const double tod = std::stod(f[1].substr(0, 2)) * 3600 +
                       std::stod(f[1].substr(2, 2)) * 60 + std::stod(f[1].substr(4));
    if (first < 0) first = tod;
    const int64_t cs = (start_utc_ns + 5'000'000) / 10'000'000 +
                       static_cast<int64_t>((tod - first) * 100 + 0.5);
    const time_t sec = static_cast<time_t>(cs / 100);
    tm t{};
    gmtime_r(&sec, &t);
    char hms[48], date[40];
    std::snprintf(hms, sizeof hms, "%02d%02d%02d.%02d", t.tm_hour, t.tm_min, t.tm_sec,
                  static_cast<int>(cs % 100));
    std::snprintf(date, sizeof date, "%02d%02d%02d", t.tm_mday, t.tm_mon + 1,
                  t.tm_year % 100);
    f[1] = hms;
    if (f[0] == "GPRMC" && f.size() > 9) f[9] = date;
    o << NmeaSentence(f) << "\r\n";
  }
  return out;
}

class GpsFake {
 public:
  static constexpr const char* kMissing =
      "gpsfake or gpsd is not installed (Debian gpsd, gpsd-clients, python3-gps)";
  static bool Available() {
    return access("/usr/bin/gpsfake", X_OK) == 0 && access("/usr/sbin/gpsd", X_OK) == 0;
  }
  // gpsfake -n (gpsd reads at once) -c cycle_s (seconds between sentences),
  // the log played in a loop, in a process group of its own with its gpsd.
  // port 0: a free one.
  explicit GpsFake(const std::filesystem::path& log, double cycle_s = 0.1, int port = 0)
      : port_(port > 0 ? port : FreeLoopbackPort()) {
    const std::string port_text = std::to_string(port_), cycle = std::to_string(cycle_s);
    pid_ = fork();
    if (pid_ == 0) {
      setpgid(0, 0);
      setenv("PATH", "/usr/sbin:/usr/bin:/sbin:/bin", 1);
      const int null = open("/dev/null", O_WRONLY | O_CLOEXEC);
      dup2(null, 1);
      execl("/usr/bin/gpsfake", "gpsfake", "-q", "-n", "-c", cycle.c_str(), "-P",
            port_text.c_str(), log.c_str(), static_cast<char*>(nullptr));
      _exit(127);
    }
    setpgid(pid_, pid_);
  }
  ~GpsFake() { Stop(); }
  int port() const { return port_; }
  std::string server() const { return "127.0.0.1:" + std::to_string(port_); }
  // True once gpsd accepts connections (gpsfake takes a second or more).
  bool WaitListening(double seconds) const {
    return WaitFor([this] { return AcceptsOnLoopback(port_); }, seconds,
                   std::chrono::milliseconds(100));
  }
  // gpsfake and its gpsd, gone (the whole process group).
  void Stop() {
    if (pid_ <= 0) return;
    kill(-pid_, SIGTERM);
    for (int k = 0; k < 100 && waitpid(pid_, nullptr, WNOHANG) == 0; ++k)
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    kill(-pid_, SIGKILL);
    waitpid(pid_, nullptr, 0);
    pid_ = -1;
  }

 private:
  int port_;
  pid_t pid_ = -1;
};

}  // namespace tensorcal::testing
