// tensorcald: the rig daemon. Opens the devices of the config, writes their raw
// stream to a capture, applies the active calibration, and streams calibrated
// tensors to every output; runs the calibration session the config names.
//
// It is a few parts, declared below in the order they are built (and torn down
// in reverse), each constructible on its own in a test (tests/parts_test.cc):
//   StatusBoard    what STATUS says, behind one lock
//   DeviceSet      the devices, their acquisition threads and SPSC queues
//   PostureWindow  what the session's sampler reads of the data
//   rig::Processor codes -> nT -> calibration -> tensor
//   rig::PositionTrack the receiver's recent fixes: each frame's position
//   RotatingCapture the raw capture, rotated by size and age
//   FanOut         the outputs (Sinks): the TCP stream, then every enabled row of
//                  the output table (daemon/sink_table.h: file, NetCDF, MQTT)
//   SessionManager the calibration session (SessionRunner)
//   TargetFinder   the live target chain, in its own thread ([targets] enabled)
// Threads and queues: docs/daemon.md. Signals only set flags that Step() reads.
//
//   Daemon d("/etc/tensorcal/tensorcal.toml");
//   if (Status s = d.Open(); !s) ...;   // in-process, as a test does
//   while (...) d.Step();               // or d.Run() until SIGTERM
#pragma once

#include <atomic>
#include <chrono>
#include <csignal>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "common/result.h"
#include "daemon/config.h"
#include "daemon/device_set.h"
#include "daemon/fan_out.h"
#include "daemon/observed_platform.h"
#include "daemon/rotating_capture.h"
#include "daemon/session.h"
#include "daemon/session_manager.h"
#include "daemon/status_board.h"
#include "daemon/stream_sink.h"
#include "daemon/target_finder.h"
#include "rig/position_track.h"
#include "rig/processor.h"

namespace tensorcal::daemon {

// Lines other threads hand to the processing loop, which publishes them (a Sink
// is only ever called on the processing thread).
class Mailbox {
 public:
  void Post(LineClass cls, std::string json);
  // Moves what was posted into *out (the caller's, reused).
  void Take(std::vector<std::pair<LineClass, std::string>>* out);

 private:
  std::mutex mu_;
  std::vector<std::pair<LineClass, std::string>> lines_;
};

class Daemon {
 public:
  explicit Daemon(std::string config_path) : config_path_(std::move(config_path)) {}
  ~Daemon();
  // Runs until SIGTERM/SIGINT; returns the process exit code.
  int Run();
  // Reads the config, opens every part and starts acquisition.
  Status Open();
  // One pass of the processing loop; false when there was nothing to do.
  bool Step();
  // The stream's port (after Open), for tests with listen = "...:0".
  int port() const;
  const StatusBoard& board() const { return board_; }
  // Puts a calibration held in memory in force (after Open), as active.json
  // would: for tests and tools that have one that no file holds.
  void UseCalibration(const calib::Calibration& cal, std::string id);
  // Async-signal-safe: what the signal handlers call.
  static void RequestStop() { stop_ = 1; }
  static void RequestReload() { reload_ = 1; }

 private:
  Status OpenOutputs();
  void OpenCapture();
  void StartSession(const Config& c);
  // A stream client's start_session (the stream's thread asks, Step() acts).
  void StartSessionNow();
  std::atomic<bool> start_asked_{false};
  bool DrainBlocks();
  bool DrainReadings();
  bool DrainGnss();
  void ShowGnss();
  void ShowClock();
  void ReopenGnss(const Config& next);
  void NewTrack();
  bool DrainMailbox();
  void ProcessBlock(const drivers::adc::AdcBlock& b);
  void ShowTemperature(const rig::TensorFrame& f);
  void CaptureReading(const drivers::tmi::TmiReading& r);
  void Reload(bool by_signal);
  void Reopen(const Config& next);
  void ApplyCalibration(const Config& c, bool announce);
  void StartTargets(const calib::Calibration& cal);
  void Beat();
  void Shutdown();

  std::string config_path_;
  Config cfg_;
  // The parts, in construction order.
  StatusBoard board_;
  std::unique_ptr<DeviceSet> devices_;
  std::unique_ptr<PostureWindow> window_;
  std::optional<rig::Processor> proc_;
  std::optional<rig::PositionTrack> track_;  // when a receiver is configured
  std::optional<drivers::gnss::Tpv> last_tpv_, last_fix_;  // for STATUS
  std::string gnss_state_;                                 // as last logged
  bool clock_warned_ = false;
  std::unique_ptr<RotatingCapture> capture_;
  FanOut out_;
  const StreamSink* stream_ = nullptr;  // in out_
  std::string calibration_json_;        // of the calibration in force ("" : none)
  Mailbox mailbox_;
  RecordBox records_;  // the platform's, from the session thread
  std::unique_ptr<SessionManager> sessions_;
  // [targets] enabled: the live chain, from the first calibration in force (its
  // noise sets the detection floor); fed each block's frames.
  std::unique_ptr<TargetFinder> targets_;
  // The processing loop's scratch and clock.
  std::optional<int64_t> t0_;  // the stream's first frame (TENSOR t = 0)
  std::vector<rig::TensorFrame> frames_;
  std::vector<std::string> texts_;
  std::vector<Line> lines_;
  std::vector<std::pair<LineClass, std::string>> posted_;
  std::vector<capture::Record> recorded_;
  std::chrono::steady_clock::time_point last_beat_;
  // A STATUS line goes to every output this often; the TCP stream leaves it out
  // (its clients ask), MQTT retains it.
  static constexpr std::chrono::seconds kStatusEvery{5};
  std::chrono::steady_clock::time_point last_status_;
  static volatile std::sig_atomic_t stop_, reload_;
};

}  // namespace tensorcal::daemon
