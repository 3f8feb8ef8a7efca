// Calibration sessions: the sampler that turns the platform through a plan,
// records a window of data at each still posture, and calibrates at the end.
//
// Files, in STATE_DIR/sessions/NAME/: postures.csv (docs/formats.md#posture-csv,
// rewritten atomically after every posture, so an interrupted session resumes from the
// last complete one), session.json (state, timings, postures kept and dropped
// with reasons, verdict and reasons), calibration.json, report.html, log.txt.
// A calibration that passes its gates becomes STATE_DIR/calibrations/active.json
// atomically (the one it replaces is kept); one that fails never does.
//
// Every file write is checked: one that fails ends the session as
// "failed: <reason>" (state(), the SESSION line's `reason`, and session.json's
// `reason` when that file can still be written).
//
// Threading: the runner has its own thread and owns the platform driver; it
// meets the processing loop only in PostureWindow (a mutex).
#pragma once

#include <array>
#include <atomic>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>

#include "calib/metrics.h"
#include "daemon/config.h"
#include "drivers/platform/manual_platform.h"
#include "drivers/platform/platform.h"
#include "formats/calibration_json.h"

namespace tensorcal::daemon {

// What the processing loop feeds and the sampler reads.
class PostureWindow {
 public:
  explicit PostureWindow(drivers::platform::StillnessOptions o) : still_(o) {}
  // Processing loop: every output frame (raw vectors, nT; the heads' smoothed
  // temperatures, °C, when [temperature] gives them) and magnetometer reading.
  void Feed(const calib::PostureVectors& raw, double t_s,
            const std::optional<std::array<double, calib::kSensors>>& head_temp_C = {});
  void FeedTmi(double field_nT, double t_s);
  // Sampler: start recording, then stop and take the window.
  void Begin();
  struct Window {
    calib::PostureVectors mean{}, sd{};
    int frames = 0;
    double tmi = 0;
    int tmi_readings = 0;
    bool still = false;  // still at the end and never moving within it
    // The heads' temperatures averaged over the window, °C: when every frame
    // of it had them.
    std::optional<std::array<double, calib::kSensors>> head_temp_C;
  };
  Window End();
  drivers::platform::StillnessDetector& stillness() { return still_; }

 private:
  drivers::platform::StillnessDetector still_;
  std::mutex mu_;
  bool recording_ = false, moved_ = false;
  calib::PostureVectors sum_{}, sq_{};
  int frames_ = 0, tmi_n_ = 0, temp_n_ = 0;
  double tmi_sum_ = 0;
  std::array<double, calib::kSensors> temp_sum_{};
};

class SessionRunner {
 public:
  struct Hooks {
    std::function<void(const std::string& line)> publish;  // SESSION lines for the stream
    std::function<void()> activated;  // a new active.json is in place
  };
  SessionRunner(Config cfg, PostureWindow* window,
                std::unique_ptr<drivers::platform::Platform> platform,
                std::string capture_path, Hooks hooks);
  ~SessionRunner();
  // True when the config names a session that has not finished yet.
  static bool Pending(const Config& cfg);
  void Start();
  void Stop();  // leaves the session resumable
  std::string state() const;
  // From Start() until its thread has finished, whatever the end.
  bool active() const { return active_; }

 private:
  struct Progress;  // what one run has done so far (session.cc)
  // The postures the calibration fits and the digest of their files.
  struct Fitted {
    calib::PostureSet postures;
    std::string digest;
    std::string no_temperature;  // why the postures' temperatures were set aside
  };
  void Run();
  void Park();  // the platform back to rest after the plan
  Status Begin(Progress* p);
  Status ReadCombined(Progress* p);
  void SetTemperaturesAside(Fitted* in);
  Status Step(size_t k, Progress* p);
  void Interrupted(Progress* p);
  // One posture, tried up to 1 + max_retries times: kept, or why not.
  Result<calib::Posture> Sample(size_t k, Progress* p);
  Result<drivers::platform::PlatformState> Move(const calib::Vec3& attitude_deg,
                                                Progress* p);
  // Writes session.json with `state`; `show`: also as state() ("done 18/20").
  Status Save(Progress* p, const std::string& state, bool show = true);
  Status SavePostures(const Progress& p);
  Status Finish(Progress* p);
  Result<Fitted> Inputs(const Progress& p);
  void NoteTemperature(const calib::Calibration& cal, Progress* p);
  Status WriteReport(const formats::CalibrationFile& file,
                     const calib::PostureSet& postures, const Progress& p);
  Status Activate(const formats::CalibrationFile& f, Progress* p);
  void Fail(Progress* p, const std::string& reason);
  void Publish(const Progress& p, const std::string& state, size_t k,
               const std::string& reason = "");
  // Appends to the session's log.txt; the first failed write is kept in
  // log_error_ and ends the session at the next check (Logged()).
  void Log(const std::string& line);
  Status Logged() const;
  Config cfg_;
  PostureWindow* window_;
  std::unique_ptr<drivers::platform::Platform> platform_;
  std::string capture_path_;
  Hooks hooks_;
  std::thread thread_;
  std::atomic<bool> stop_{false};
  std::atomic<bool> active_{false};
  mutable std::mutex mu_;
  std::string state_ = "idle";
  std::string log_error_;  // the session thread's; empty while log.txt writes
};

}  // namespace tensorcal::daemon
