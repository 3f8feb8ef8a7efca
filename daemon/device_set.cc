// DeviceSet: the devices, their threads and queues.
#include "daemon/device_set.h"

#include <spdlog/spdlog.h>

#include <chrono>

#include "daemon/session.h"
#include "drivers/registry.h"
#include "formats/scenario_toml.h"

namespace tensorcal::daemon {

namespace adc = drivers::adc;
namespace tmi = drivers::tmi;
namespace platform = drivers::platform;

DeviceSet::DeviceSet(const Config& c, StatusBoard* board, size_t queue)
    : cfg_(c),
      board_(board),
      blocks_(queue),
      readings_(queue),
      rejected_(queue),
      tpvs_(queue) {}

Result<std::unique_ptr<DeviceSet>> DeviceSet::Open(const Config& c, StatusBoard* board,
                                                   size_t queue) {
  std::unique_ptr<DeviceSet> d(new DeviceSet(c, board, queue));
  d->playback_ = capture::CapturePlayback(c.replay_capture);
  // The simulated platform's server is the rig's peer, not a backend: it lives
  // as long as the devices, and each session connects to it through the table.
  if (c.platform_driver == "sim") {
    if (Status s = d->OpenSimPlatform(); !s) return Error(s.error());
  }
  // The receiver first: a simulated one is the path the simulated card follows.
  if (Status s = d->OpenGnss(c); !s) return Error(s.error());
  auto a = d->MakeAdc(c);
  if (!a) return Error(a.error());
  d->adc_ = std::move(*a);
  if (Status s = d->OpenTmi(c); !s) return Error(s.error());
  board->SetDevice("adc", d->adc_->name());
  board->SetDevice("tmi", d->tmi_->name());
  if (d->gnss_->reports()) board->SetDevice("gnss", d->gnss_name_);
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

Result<std::unique_ptr<adc::AdcDevice>> DeviceSet::MakeAdc(const Config& c) {
  if (c.replay_capture != cfg_.replay_capture)
    playback_ = capture::CapturePlayback(c.replay_capture);
  drivers::AdcSettings s;
  if (!c.sim_scenario.empty()) {  // presets, noise, temperature profile
    auto f = formats::ReadScenarioToml(c.sim_scenario);
    if (!f) return Error("adc sim: " + f.error());
    s.sim.scenario = f->scenario;
  }
  s.adc = c.adc;
  s.sim.nt_per_v = c.rig.nt_per_v;
  s.sim.unplug_at_s = c.sim_unplug_at_s;
  s.sim.unplug_for_s = c.sim_unplug_for_s;
  s.sim.scenario.baseline_m = c.rig.baseline_m;
  if (sim_platform_) {  // the simulated card sees the simulated platform turn
    platform::SimPlatform* p = sim_platform_.get();
    s.sim.attitude = [p](double) {
      const calib::Vec3 a = p->attitude() * calib::kDeg;
      return calib::AttitudeMatrix(a.x(), a.y(), a.z());
    };
  }
  if (gnss_ && gnss_->survey()) {  // the card and the receiver drive one survey
    const sim::SurveyWorld world{*gnss_->survey(), c.height_m, c.sim_targets};
    s.sim.fields = [world, scenario = s.sim.scenario,
                    attitude = s.sim.attitude](double t) {
      return sim::FieldsInPlatform(scenario, world, t, attitude(t));
    };
    s.sim.fields_origin_mono_ns = gnss_->survey_start_mono_ns();
  }
  s.playback = playback_;
  return drivers::Open<drivers::Kind::kAdc>(c.adc_driver, s);
}

Status DeviceSet::OpenTmi(const Config& c) {
  drivers::TmiSettings s;
  s.serial = c.tmi_serial;
  s.modbus = c.tmi_modbus;
  s.sim.rate_hz = 10;
  s.sim.garbage_fraction = c.sim_tmi_garbage;
  s.playback = playback_;
  Result<std::unique_ptr<tmi::TmiSource>> t =
      drivers::Open<drivers::Kind::kTmi>(c.tmi_driver, s);
  if (!t) return Error(t.error());
  tmi_ = std::move(*t);
  return Status::Ok();
}

Status DeviceSet::OpenGnss(const Config& c) {
  drivers::GnssSettings s;
  s.gpsd = c.gnss_gpsd;
  s.sim = c.gnss_sim;
  s.sim.hold = survey_hold_;
  s.playback = playback_;
  auto g = drivers::Open<drivers::Kind::kGnss>(c.gnss_driver, s);
  if (!g) return Error(g.error());
  gnss_ = std::move(*g);
  gnss_name_ = gnss_->name();
  std::lock_guard<std::mutex> l(link_mu_);
  link_ = GnssLink{.state = gnss_->state(),
                   .why = gnss_->why(),
                   .counters = gnss_->counters(),
                   .reports = gnss_->reports()};
  return Status::Ok();
}

void DeviceSet::HoldSurvey(bool hold) {
  if (!gnss_ || !gnss_->survey()) return;
  const double t_s = static_cast<double>(drivers::Timestamp::Now().mono_ns -
                                         gnss_->survey_start_mono_ns()) /
                     1e9;
  if (hold) {
    survey_hold_->Hold(t_s);
  } else {
    survey_hold_->Release(t_s);
  }
}

GnssLink DeviceSet::gnss_link() const {
  std::lock_guard<std::mutex> l(link_mu_);
  return link_;
}

Status DeviceSet::Start() {
  if (Status s = adc_->Start(); !s) return s;
  StartAdcThread();
  StartTmiThread();
  StartGnssThread();
  return Status::Ok();
}

void DeviceSet::Stop() {
  StopAdcThread();
  StopTmiThread();
  StopGnssThread();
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

void DeviceSet::StartGnssThread() {
  gnss_running_ = true;
  gnss_thread_ = std::thread([this] { GnssLoop(); });
}

void DeviceSet::StopGnssThread() {
  gnss_running_ = false;
  if (gnss_thread_.joinable()) gnss_thread_.join();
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
  std::vector<tmi::TmiRejected> rejected;
  while (tmi_running_) {
    got.clear();
    rejected.clear();
    const Status s = tmi_->Poll(100, &got);
    tmi_->TakeRejected(&rejected);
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
    for (tmi::TmiRejected& r : rejected) {
      if (!rejected_.Push(std::move(r))) board_->Add(Counter::kQueueDrops);
    }
  }
}

// The receiver's thread: its reports to the processing loop, its connection
// to the board. A server that went away is retried by the source itself.
void DeviceSet::GnssLoop() {
  std::vector<drivers::gnss::Tpv> got;
  while (gnss_running_) {
    got.clear();
    const Status s = gnss_->Poll(100, &got);
    for (drivers::gnss::Tpv& t : got) {
      if (!tpvs_.Push(std::move(t))) board_->Add(Counter::kQueueDrops);
    }
    ShowGnss(s);
  }
}

void DeviceSet::ShowGnss(const Status& polled) {
  if (!polled) {
    board_->Add(Counter::kDeviceErrors);
    spdlog::error("{}", polled.error());
    board_->DeviceError("gnss", polled.error());
  }
  const drivers::gnss::GnssState state = gnss_->state();
  {
    std::lock_guard<std::mutex> l(link_mu_);
    const bool was_down = link_.state == drivers::gnss::GnssState::kDisconnected;
    link_.state = state;
    link_.why = gnss_->why();
    link_.counters = gnss_->counters();
    if (polled && was_down && state != drivers::gnss::GnssState::kDisconnected)
      spdlog::info("{}: connected", gnss_name_);
  }
  if (!gnss_->reports()) return;
  if (state == drivers::gnss::GnssState::kDisconnected) {
    board_->DeviceState("gnss", "disconnected: " + gnss_->why());
  } else if (polled) {
    board_->DeviceState("gnss", "ok");
  }
}

Status DeviceSet::ReopenGnss(const Config& next) {
  StopGnssThread();
  std::unique_ptr<drivers::gnss::GnssSource> old = std::move(gnss_);
  const std::string old_name = gnss_name_;
  if (next.replay_capture != cfg_.replay_capture)
    playback_ = capture::CapturePlayback(next.replay_capture);
  Status st = OpenGnss(next);
  if (!st) {
    gnss_ = std::move(old);
    gnss_name_ = old_name;
  } else {
    TakeSections(next, kGnssSections, &cfg_);
    if (gnss_->reports()) board_->SetDevice("gnss", gnss_name_);
  }
  StartGnssThread();
  return st;
}

Status DeviceSet::ReopenTmi(const Config& next) {
  StopTmiThread();
  std::unique_ptr<tmi::TmiSource> old = std::move(tmi_);
  if (next.replay_capture != cfg_.replay_capture)
    playback_ = capture::CapturePlayback(next.replay_capture);
  Status st = OpenTmi(next);
  if (!st) {
    tmi_ = std::move(old);
  } else {
    TakeSections(next, kTmiSections, &cfg_);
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
    TakeSections(next, kAdcSections, &cfg_);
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
  drivers::PlatformSettings s;
  s.platform = c.platform;
  if (sim_platform_)
    s.platform.endpoint = "tcp://127.0.0.1:" + std::to_string(sim_platform_->port());
  s.stillness = &w->stillness();
  s.say = [](const std::string& say) { spdlog::warn("{}", say); };
  s.playback = playback_;
  return drivers::Open<drivers::Kind::kPlatform>(c.platform_driver, s);
}

}  // namespace tensorcal::daemon
