// A simulated magnetometer: writes readings at the instrument's rate into a pty,
// as a GSM-19 (or G-882) would into a serial port. The other end is a real tty
// (`slave_path()`), read by the same serial driver as the real instrument.
//
//   SimTmiOptions o;
//   o.field = [](double t) { return 55000 + 0.01 * t; };
//   auto sim = SimTmi::Create(o);          // opens the pty
//   (*sim)->Start();                       // a thread writes lines until Stop()
//   OpenSerialTmi({.device = (*sim)->slave_path()});
#pragma once

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include "common/result.h"
#include "drivers/tmi/line_parser.h"
#include "drivers/tmi/tmi.h"

namespace tensorcal::drivers::tmi {

struct SimTmiOptions {
  double rate_hz = 2.0;                    // readings per second
  LineFormat format = LineFormat::kGsm19;  // kGsm19 or kG882
  std::function<double(double t_s)> field = [](double) { return 55000.0; };  // nT
  double noise_nT = 0.02;           // Gaussian, on each reading
  int quality = 99;                 // GSM-19 QQ (G-882: signal 1000)
  double low_quality_fraction = 0;  // readings sent with quality 10
  double garbage_fraction = 0;      // lines of noise bytes instead of a reading
  double dropout_fraction = 0;      // readings not sent at all
  double torn_fraction = 0;         // readings cut short (no line end)
  uint64_t seed = 1;

  bool IsValid(std::string* error) const;
};

class SimTmi {
 public:
  static Result<std::unique_ptr<SimTmi>> Create(const SimTmiOptions& options);
  ~SimTmi();
  const std::string& slave_path() const { return slave_path_; }
  void Start();
  void Stop();
  uint64_t lines_written() const { return written_.load(); }
  // One line as the instrument formats it (for tests and the capture docs).
  static std::string FormatLine(LineFormat f, double t_s, double field_nT, int quality);

 private:
  SimTmi(SimTmiOptions o, int master, int slave, std::string path)
      : options_(std::move(o)),
        master_(master),
        slave_(slave),
        slave_path_(std::move(path)) {}
  void Run();
  SimTmiOptions options_;
  int master_, slave_;
  std::string slave_path_;
  std::mutex mu_;
  std::condition_variable wake_;  // Stop() interrupts the wait between lines
  bool stop_ = false;             // guarded by mu_
  std::atomic<uint64_t> written_{0};
  std::thread thread_;
};

// The simulated instrument and the serial backend reading its pty, as one
// source (driver = "sim"): `serial` gives the speed and the parser, its device
// is the pty's. The simulator runs until the source is destroyed.
Result<std::unique_ptr<TmiSource>> OpenSimTmi(const SimTmiOptions& sim,
                                              const SerialOptions& serial);

}  // namespace tensorcal::drivers::tmi
