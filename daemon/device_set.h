// DeviceSet: the devices of a config, opened, each with its acquisition thread
// and the lock-free queue that carries its data to the processing loop, and
// their state on the status board.
//
//   StatusBoard board;
//   auto devices = DeviceSet::Open(config, &board);     // errors name the device
//   (*devices)->Start();
//   while (auto b = (*devices)->PopBlock()) { ... }     // processing thread
//
// A block that finds the queue full is dropped and the next one that gets in
// carries the gap (gap_before, with how many blocks and frames were lost), so
// every lost frame is a gap downstream: in TENSOR, STATUS and the capture.
//
// Threading: one thread per device (the card, the magnetometer, the receiver)
// owns its driver
// between Start() and Stop(); PopBlock/PopReading on one consumer thread; the
// rest on the thread that owns the DeviceSet. The simulators (a Modbus platform
// server, a magnetometer on a pty) run threads of their own.
#pragma once

#include <atomic>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>

#include "capture/replay.h"
#include "common/result.h"
#include "daemon/config.h"
#include "daemon/spsc_queue.h"
#include "daemon/status_board.h"
#include "drivers/adc/adc.h"
#include "drivers/gnss/gnss.h"
#include "drivers/platform/platform.h"
#include "drivers/platform/sim_platform.h"
#include "drivers/tmi/tmi.h"

namespace tensorcal::daemon {

class PostureWindow;

// The receiver's connection as its thread last saw it (STATUS's gnss member).
struct GnssLink {
  drivers::gnss::GnssState state = drivers::gnss::GnssState::kNoFix;
  std::string why;  // when disconnected
  drivers::gnss::GnssCounters counters;
  bool reports = false;  // false for "none": frames carry no position
};

class DeviceSet {
 public:
  // queue: blocks (and readings) held between a device and the processing loop.
  static Result<std::unique_ptr<DeviceSet>> Open(const Config& c, StatusBoard* board,
                                                 size_t queue = 512);
  ~DeviceSet();
  // Starts the card and both acquisition threads.
  Status Start();
  void Stop();
  std::optional<drivers::adc::AdcBlock> PopBlock() { return blocks_.Pop(); }
  std::optional<drivers::tmi::TmiReading> PopReading() { return readings_.Pop(); }
  // What the magnetometer said that was no reading (for the capture and TMI).
  std::optional<drivers::tmi::TmiRejected> PopRejected() { return rejected_.Pop(); }
  // The receiver's reports, in arrival order.
  std::optional<drivers::gnss::Tpv> PopTpv() { return tpvs_.Pop(); }
  GnssLink gnss_link() const;
  // Reopen one device with next's settings while the other keeps streaming. On
  // failure the device keeps its old settings and the error says why.
  Status ReopenAdc(const Config& next);
  Status ReopenTmi(const Config& next);
  Status ReopenGnss(const Config& next);
  // The platform for a session (each session has its own connection).
  Result<std::unique_ptr<drivers::platform::Platform>> OpenPlatform(
      const Config& c, PostureWindow* window) const;
  std::string adc_name() const { return adc_->name(); }
  std::string tmi_name() const { return tmi_->name(); }
  std::string gnss_name() const { return gnss_name_; }
  // The simulated survey (a "sim" receiver) stands still while held, drives on
  // when released: the daemon holds it while a calibration session runs, as a
  // crew keeps the rig still while the platform turns. Nothing for a real one.
  void HoldSurvey(bool hold);
  // The settings in force (the device sections of the config last opened).
  const Config& config() const { return cfg_; }

 private:
  DeviceSet(const Config& c, StatusBoard* board, size_t queue);
  Status OpenSimPlatform();
  Result<std::unique_ptr<drivers::adc::AdcDevice>> MakeAdc(const Config& c);
  Status OpenTmi(const Config& c);
  Status OpenGnss(const Config& c);
  void StartAdcThread();
  void StartTmiThread();
  void StartGnssThread();
  void StopAdcThread();
  void StopTmiThread();
  void StopGnssThread();
  void GnssLoop();
  void ShowGnss(const Status& polled);  // the gnss thread
  void AdcLoop();
  void AdcEvents(const std::vector<drivers::adc::AdcEvent>& events);
  void PushBlock(drivers::adc::AdcBlock&& b);  // the ADC thread
  void TmiLoop();

  Config cfg_;
  StatusBoard* board_;                           // lent, outlives this
  std::shared_ptr<drivers::Playback> playback_;  // adc.capture, read by "replay"
  std::unique_ptr<drivers::platform::SimPlatform> sim_platform_;  // driver = "sim"
  std::unique_ptr<drivers::adc::AdcDevice> adc_;
  std::unique_ptr<drivers::tmi::TmiSource> tmi_;
  std::unique_ptr<drivers::gnss::GnssSource> gnss_;  // its thread's while it runs
  std::string gnss_name_;
  // The simulated survey's hold, shared by the card's and the receiver's copies
  // of the pattern; one for the daemon's life, so a reopened receiver keeps it.
  std::shared_ptr<sim::SurveyHold> survey_hold_ = std::make_shared<sim::SurveyHold>();
  SpscQueue<drivers::adc::AdcBlock> blocks_;
  SpscQueue<drivers::tmi::TmiReading> readings_;
  SpscQueue<drivers::tmi::TmiRejected> rejected_;
  SpscQueue<drivers::gnss::Tpv> tpvs_;
  mutable std::mutex link_mu_;
  GnssLink link_;  // under link_mu_: the gnss thread writes, STATUS reads
  std::atomic<bool> adc_running_{false}, tmi_running_{false}, gnss_running_{false};
  std::atomic<bool> adc_reopened_{false};       // mark a gap on the first block after
  uint64_t lost_blocks_ = 0, lost_frames_ = 0;  // the ADC thread: not yet reported
  std::thread adc_thread_, tmi_thread_, gnss_thread_;
};

}  // namespace tensorcal::daemon
