// DeviceSet: the devices, their threads and queues.
#include "daemon/device_set.h"

#include <spdlog/spdlog.h>

#include <chrono>

#include "daemon/session.h"
#include "drivers/adc/sim_adc.h"
#include "drivers/platform/manual_platform.h"
#include "drivers/tmi/modbus_tmi.h"
#include "formats/scenario_toml.h"

namespace tensorcal::daemon {

namespace adc = drivers::adc;
namespace tmi = drivers::tmi;
namespace platform = drivers::platform;

DeviceSet::DeviceSet(const Config& c, StatusBoard* board, size_t queue)
    : cfg_(c), board_(board), blocks_(queue), readings_(queue) {}

Result<std::unique_ptr<DeviceSet>> DeviceSet::Open(const Config& c, StatusBoard* board,
                                                   size_t queue) {
  std::unique_ptr<DeviceSet> d(new DeviceSet(c, board, queue));
  if (c.adc_driver == "replay" || c.tmi_driver == "replay") {
    auto rec = capture::Recording::Load(c.replay_capture);
    if (!rec) return Error(rec.error());
    d->recording_ = *rec;
  }
  if (c.platform_driver == "sim") {
    if (Status s = d->OpenSimPlatform(); !s) return Error(s.error());
  }
  auto a = d->MakeAdc(c);
  if (!a) return Error(a.error());
  d->adc_ = std::move(*a);
  if (Status s = d->OpenTmi(c); !s) return Error(s.error());
  board->SetDevice("adc", d->adc_->name());
  board->SetDevice("tmi", d->tmi_->name());
  board->SetDevice("platform", "platform " + c.platform_driver);
  return d;
}

DeviceSet::~DeviceSet() { Stop(); }

Status DeviceSet::OpenSimPlatform() {
  platform::SimPlatformOptions so;
  so.listen = cfg_.platform.endpoint;
  so.rate_deg_s = 360;
  so.settle_s = 0.05;
  so.silent_after_s = cfg_.sim_platform_silent_after_s;  // fault injection
  so.silent_for_s = cfg_.sim_platform_silent_for_s;
  auto sim = platform::SimPlatform::Create(so);
  if (!sim) return Error(sim.error());
  sim_platform_ = std::move(*sim);
  sim_platform_->Start();
  return Status::Ok();
}

Result<std::unique_ptr<adc::AdcDevice>> DeviceSet::MakeAdc(const Config& c) const {
  if (c.adc_driver == "usb") return adc::OpenUsbAdc(c.adc);
  if (c.adc_driver == "replay") return capture::MakeReplayAdc(recording_, true);
  adc::SimAdcOptions so;
  if (!c.sim_scenario.empty()) {  // presets, noise, temperature profile
    auto f = formats::ReadScenarioToml(c.sim_scenario);
    if (!f) return Error("adc sim: " + f.error());
    so.scenario = f->scenario;
  }
  so.adc = c.adc;
  so.nt_per_v = c.rig.nt_per_v;
  so.unplug_at_s = c.sim_unplug_at_s;
  so.unplug_for_s = c.sim_unplug_for_s;
  so.scenario.baseline_m = c.rig.baseline_m;
  if (sim_platform_) {  // the simulated card sees the simulated platform turn
    platform::SimPlatform* p = sim_platform_.get();
    so.attitude = [p](double) {
      const calib::Vec3 a = p->attitude() * calib::kDeg;
      return calib::AttitudeMatrix(a.x(), a.y(), a.z());
    };
  }
  return adc::MakeSimAdc(so);
}

Status DeviceSet::OpenTmi(const Config& c) {
  std::unique_ptr<tmi::SimTmi> sim;
  Result<std::unique_ptr<tmi::TmiSource>> t = Error("no magnetometer");
  if (c.tmi_driver == "sim") {
    tmi::SimTmiOptions so;
    so.rate_hz = 10;
    so.garbage_fraction = c.sim_tmi_garbage;
    auto s = tmi::SimTmi::Create(so);
    if (!s) return Error(s.error());
    sim = std::move(*s);
    sim->Start();
    tmi::SerialOptions o = c.tmi_serial;
    o.device = sim->slave_path();
    t = tmi::OpenSerialTmi(o);
  } else if (c.tmi_driver == "serial") {
    t = tmi::OpenSerialTmi(c.tmi_serial);
  } else if (c.tmi_driver == "modbus") {
    t = tmi::OpenModbusTmi(c.tmi_modbus);
  } else {
    t = capture::MakeReplayTmi(recording_, true, c.tmi_serial.parser);
  }
  if (!t) return Error(t.error());
  tmi_ = std::move(*t);
  sim_tmi_ = std::move(sim);  // after: the old simulator outlives the old driver
  return Status::Ok();
}

Status DeviceSet::Start() {
  if (Status s = adc_->Start(); !s) return s;
  StartAdcThread();
  StartTmiThread();
  return Status::Ok();
}

void DeviceSet::Stop() {
  StopAdcThread();
  StopTmiThread();
  if (adc_) {
    if (Status s = adc_->Stop(); !s) spdlog::warn("{}", s.error());
  }
}

void DeviceSet::StartAdcThread() {
  adc_running_ = true;
  adc_thread_ = std::thread([this] { AdcLoop(); });
}

void DeviceSet::StartTmiThread() {
  tmi_running_ = true;
  tmi_thread_ = std::thread([this] { TmiLoop(); });
}

void DeviceSet::StopAdcThread() {
  adc_running_ = false;
  if (adc_thread_.joinable()) adc_thread_.join();
}

void DeviceSet::StopTmiThread() {
  tmi_running_ = false;
  if (tmi_thread_.joinable()) tmi_thread_.join();
}

void DeviceSet::AdcLoop() {
  std::vector<adc::AdcBlock> got;
  std::vector<adc::AdcEvent> events;
  while (adc_running_) {
    got.clear();
    events.clear();
    if (Status s = adc_->Poll(20, &got, &events); !s) {
      board_->Add(Counter::kDeviceErrors);
      spdlog::error("{}", s.error());
      board_->DeviceError("adc", s.error());
    }
    AdcEvents(events);
    for (adc::AdcBlock& b : got) PushBlock(std::move(b));
  }
}

void DeviceSet::AdcEvents(const std::vector<adc::AdcEvent>& events) {
  for (const adc::AdcEvent& e : events) {
    if (e.kind == adc::AdcEvent::Kind::kUnplugged) {
      board_->Add(Counter::kAdcUnplugs);
      board_->DeviceState("adc", "unplugged");
    } else if (e.kind == adc::AdcEvent::Kind::kReconnected) {
      board_->DeviceState("adc", "ok");
    }
    spdlog::warn("{}", e.detail);
  }
}

void DeviceSet::PushBlock(adc::AdcBlock&& b) {
  if (adc_reopened_.exchange(false)) {
    b.gap_before = true;
    b.gap_reason = "the card was reopened by a reload";
  }
  std::string lost;
  if (lost_blocks_ > 0) {  // blocks this thread could not queue: a gap before b
    lost = std::to_string(lost_blocks_) + " blocks (" + std::to_string(lost_frames_) +
           " frames) dropped: the processing loop fell behind";
    b.gap_reason = b.gap_before ? b.gap_reason + "; " + lost : lost;
    b.gap_before = true;
  }
  const size_t frames = b.frames();
  if (blocks_.Push(std::move(b))) {
    lost_blocks_ = lost_frames_ = 0;
    return;
  }
  board_->Add(Counter::kQueueDrops);
  ++lost_blocks_;
  lost_frames_ += frames;
}

void DeviceSet::TmiLoop() {
  std::vector<tmi::TmiReading> got;
  while (tmi_running_) {
    got.clear();
    const Status s = tmi_->Poll(100, &got);
    board_->Set(Counter::kTmiGarbage,
                tmi_->counters().garbage + tmi_->counters().overlong);
    board_->Set(Counter::kTmiLowQuality, tmi_->counters().low_quality);
    if (!s) {
      board_->Add(Counter::kDeviceErrors);
      spdlog::error("{}", s.error());
      board_->DeviceError("tmi", s.error());
      std::this_thread::sleep_for(std::chrono::milliseconds(500));
    } else if (!got.empty()) {
      board_->DeviceState("tmi", "ok");
    }
    for (tmi::TmiReading& r : got) {
      if (!readings_.Push(std::move(r))) board_->Add(Counter::kQueueDrops);
    }
  }
}

Status DeviceSet::ReopenTmi(const Config& next) {
  StopTmiThread();
  std::unique_ptr<tmi::TmiSource> old = std::move(tmi_);
  std::unique_ptr<tmi::SimTmi> old_sim = std::move(sim_tmi_);
  Status st = OpenTmi(next);
  if (!st) {
    tmi_ = std::move(old);
    sim_tmi_ = std::move(old_sim);
  } else {
    TakeTmiSettings(next, &cfg_);
    board_->SetDevice("tmi", tmi_->name());
  }
  StartTmiThread();
  return st;
}

Status DeviceSet::ReopenAdc(const Config& next) {
  StopAdcThread();
  if (Status s = adc_->Stop(); !s) spdlog::warn("{}", s.error());
  Result<std::unique_ptr<adc::AdcDevice>> fresh = MakeAdc(next);
  Status st = fresh ? (*fresh)->Start() : Status(Error(fresh.error()));
  if (st) {
    adc_ = std::move(*fresh);
    TakeAdcSettings(next, &cfg_);
    board_->SetDevice("adc", adc_->name());
  } else if (Status again = adc_->Start(); !again) {
    spdlog::error("{}", again.error());
  }
  adc_reopened_ = true;
  StartAdcThread();
  return st;
}

Result<std::unique_ptr<platform::Platform>> DeviceSet::OpenPlatform(
    const Config& c, PostureWindow* w) const {
  if (c.platform_driver == "sim" || c.platform_driver == "modbus") {
    platform::PlatformOptions o = c.platform;
    if (sim_platform_)
      o.endpoint = "tcp://127.0.0.1:" + std::to_string(sim_platform_->port());
    return platform::OpenModbusPlatform(o);
  }
  if (c.platform_driver == "manual") {
    return platform::MakeManualPlatform(
        &w->stillness(), [](const std::string& say) { spdlog::warn("{}", say); });
  }
  return capture::MakeReplayPlatform(recording_);
}

}  // namespace tensorcal::daemon
