// tensorcald: the rig daemon, as a loop over its parts.
#include "daemon/daemon.h"

#include <spdlog/spdlog.h>
#include <sys/stat.h>
#include <systemd/sd-daemon.h>

#include <filesystem>
#include <nlohmann/json.hpp>
#include <thread>

#include "daemon/reload_plan.h"
#include "daemon/time_status.h"
#include "formats/atomic_file.h"
#include "formats/calibration_json.h"
#include "rig/lines.h"

namespace tensorcal::daemon {

volatile std::sig_atomic_t Daemon::stop_ = 0;
volatile std::sig_atomic_t Daemon::reload_ = 0;

namespace {

namespace fs = std::filesystem;

// [stream] control_token_file: one line of at least 16 characters, in a file
// that neither group nor others can read.
Result<std::string> ReadControlToken(const std::string& path) {
  struct stat st {};
  if (stat(path.c_str(), &st) != 0) return Error(path + ": cannot read it");
  if (st.st_mode & 077)
    return Error(path + ": readable by group or others (chmod 600 " + path + ")");
  Result<std::string> text = formats::ReadFile(path);
  if (!text) return Error(text.error());
  std::string token = text->substr(0, text->find('\n'));
  while (!token.empty() && (token.back() == '\r' || token.back() == ' '))
    token.pop_back();
  if (token.size() < 16) return Error(path + ": the token is shorter than 16 characters");
  return token;
}

// The active calibration (STATE_DIR/calibrations/active.json), if any.
std::optional<formats::CalibrationFile> ActiveCalibration(const Config& c,
                                                          std::string* id) {
  const fs::path p = fs::path(c.state_dir) / "calibrations" / "active.json";
  if (!fs::exists(p)) return std::nullopt;
  auto f = formats::ReadCalibrationJson(p.string());
  if (!f) {
    spdlog::error("{}", f.error());
    return std::nullopt;
  }
  if (!f->cal.quality.pass) {
    spdlog::error("{}: the calibration failed its quality gates; not applied",
                  p.string());
    return std::nullopt;
  }
  *id = f->created.empty() ? p.string() : f->created;
  return *f;
}

int Decimation(const Config& c) {
  return std::max(1, static_cast<int>(c.adc.rate_hz / c.output_rate_hz));
}

Status CreateStateFolders(const Config& c) {
  std::error_code ec;
  for (const char* sub : {"captures", "calibrations", "sessions"}) {
    fs::create_directories(fs::path(c.state_dir) / sub, ec);
    if (ec) return Error(c.state_dir + ": cannot create " + sub + ": " + ec.message());
  }
  return Status::Ok();
}

}  // namespace

void Mailbox::Post(LineClass cls, std::string json) {
  std::lock_guard<std::mutex> l(mu_);
  lines_.emplace_back(cls, std::move(json));
}

void Mailbox::Take(std::vector<std::pair<LineClass, std::string>>* out) {
  out->clear();
  std::lock_guard<std::mutex> l(mu_);
  out->swap(lines_);
}

Daemon::~Daemon() {
  sessions_.reset();  // its thread posts lines and reads the window
  for (const auto& s : out_.sinks()) board_.Unwatch(s.get());  // STATUS stops asking
}

int Daemon::port() const { return stream_ ? stream_->server().port() : 0; }

Status Daemon::Open() {
  ConfigCheck check = CheckConfig(config_path_);
  for (const std::string& p : check.problems) spdlog::error("{}", p);
  if (!check.ok()) return Error(config_path_ + ": the config has problems");
  cfg_ = check.config;
  spdlog::set_level(spdlog::level::from_str(cfg_.log_level));
  if (Status s = CreateStateFolders(cfg_); !s) return s;
  auto devices = DeviceSet::Open(cfg_, &board_);
  if (!devices) return Error(devices.error());
  devices_ = std::move(*devices);
  window_ = std::make_unique<PostureWindow>(drivers::platform::StillnessOptions{
      static_cast<size_t>(std::max(10.0, cfg_.output_rate_hz * 0.5)), cfg_.still_sd_nT,
      cfg_.still_hold_s});
  proc_.emplace(cfg_.rig, Decimation(cfg_));
  NewTrack();
  ApplyCalibration(cfg_, false);
  if (Status s = OpenOutputs(); !s) return s;
  if (cfg_.capture) OpenCapture();
  sessions_ = std::make_unique<SessionManager>(
      window_.get(), &board_, &records_,
      [this](const std::string& l) { mailbox_.Post(LineClass::kSession, l); });
  last_beat_ = std::chrono::steady_clock::now();
  ShowClock();
  return devices_->Start();
}

Status Daemon::OpenOutputs() {
  StreamOptions so;
  so.listen = cfg_.listen;
  so.client_queue = static_cast<size_t>(cfg_.client_queue);
  so.max_clients = static_cast<size_t>(cfg_.max_clients);
  so.accept_backoff_ms = cfg_.accept_backoff_ms;
  so.version_line = rig::VersionLine("tensorcal " TENSORCAL_VERSION);
  if (!cfg_.control_token_file.empty()) {
    auto token = ReadControlToken(cfg_.control_token_file);
    if (!token) return Error("stream.control_token_file: " + token.error());
    so.control_token = *token;
  }
  // The board outlives the server (declared first), so STATUS can always read it.
  auto server = StreamServer::Start(
      so, [this] { return board_.Report(); }, [this] { start_asked_ = true; });
  if (!server) return Error(server.error());
  spdlog::info("stream on {} (port {})", cfg_.listen, (*server)->port());
  auto stream = std::make_unique<StreamSink>(std::move(*server));
  stream_ = stream.get();
  out_.Add(std::move(stream));
  const SinkContext context{.state_dir = cfg_.state_dir,
                            .config_path = config_path_,
                            .rig_json = cfg_.rig.ToJson()};
  for (const SinkRow& row : SinkRows()) {
    if (!row.enabled(cfg_.sinks)) continue;
    auto sink = row.open(cfg_.sinks, context);
    if (!sink) return Error(sink.error());
    out_.Add(std::move(*sink));
  }
  // What corrects the frames from here on, before the first of them.
  out_.SetCalibration(proc_->calibration_id(), calibration_json_);
  for (const auto& s : out_.sinks()) board_.Watch(s.get());
  return Status::Ok();
}

void Daemon::OpenCapture() {
  nlohmann::ordered_json h;
  h["format"] = "tensorcal-capture/1";
  h["rig"] = nlohmann::json::parse(cfg_.rig.ToJson());
  h["devices"] = {{"adc", devices_->adc_name()}, {"tmi", devices_->tmi_name()}};
  if (cfg_.targets_enabled) {  // what `replay --targets` needs to find the same
    const locate::Options& t = cfg_.targets;
    h["targets"] = {{"threshold_sigma", t.threshold_sigma},
                    {"window_m", t.window_m},
                    {"min_separation_m", t.min_separation_m},
                    {"max_depth_m", t.max_depth_m},
                    {"decimate", Decimation(cfg_)}};
  }
  if (track_) {  // the replay then gives every frame its position, as here
    h["devices"]["gnss"] = devices_->gnss_name();
    h["gnss"] = {{"device", devices_->gnss_name()},
                 {"stale_s", cfg_.gnss_stale_s},
                 {"heading_offset_deg", cfg_.gnss_heading_offset_deg}};
  }
  capture_ = std::make_unique<RotatingCapture>(
      RotatingCaptureOptions{(fs::path(cfg_.state_dir) / "captures").string(),
                             cfg_.capture_rotate_mb, cfg_.capture_rotate_h},
      h.dump());
  // A failure is logged by the capture, shown in STATUS and retried by Tick().
  if (capture_->Open()) spdlog::info("capture {}", capture_->path());
  board_.SetOutput("capture", capture_->Health());
}

void Daemon::StartSessionNow() {
  if (sessions_->running()) {
    spdlog::warn("start_session: session {} is already running", cfg_.session);
  } else if (cfg_.session.empty()) {
    spdlog::warn("start_session: no [calibration] session is configured");
  } else if (!SessionRunner::Pending(cfg_)) {
    spdlog::warn(
        "start_session: session {} has already run ({}); name a new one in "
        "[calibration] session and reload",
        cfg_.session, sessions_->state());
  } else {
    StartSession(cfg_);
  }
}

void Daemon::StartSession(const Config& c) {
  Result<bool> started =
      sessions_->MaybeStart(c, *devices_, capture_ ? capture_->path() : "");
  if (!started) return spdlog::error("{}", started.error());
  if (!*started) return;
  devices_->HoldSurvey(true);  // before the platform moves; Beat() releases it
  spdlog::info("session {} started (plan {})", c.session, c.plan);
  sd_notifyf(0, "STATUS=calibration session %s running", c.session.c_str());
}

int Daemon::Run() {
  if (Status s = Open(); !s) {
    spdlog::error("{}", s.error());
    return 1;
  }
  sd_notify(0, "READY=1\nSTATUS=streaming");
  StartSession(cfg_);
  spdlog::info("ready: {} → {} frames/s, output {} Hz", devices_->adc_name(),
               cfg_.adc.rate_hz, cfg_.output_rate_hz);
  while (!stop_) {
    if (!Step()) std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  Shutdown();
  return 0;
}

bool Daemon::Step() {
  const bool fixes = DrainGnss();  // first: the blocks after them see them
  const bool blocks = DrainBlocks();
  const bool readings = DrainReadings();
  const bool posted = DrainMailbox();
  if (capture_) capture_->Tick();
  const bool activated = sessions_->TakeActivated();
  if (reload_ || activated) {
    const bool by_signal = reload_;
    reload_ = 0;
    Reload(by_signal);
  }
  Beat();
  return fixes || blocks || readings || posted;
}

bool Daemon::DrainBlocks() {
  bool any = false;
  while (std::optional<drivers::adc::AdcBlock> b = devices_->PopBlock()) {
    any = true;
    ProcessBlock(*b);
  }
  return any;
}

void Daemon::ProcessBlock(const drivers::adc::AdcBlock& b) {
  board_.Add(Counter::kBlocks);
  board_.Add(Counter::kFrames, b.frames());
  if (b.gap_before) board_.Add(Counter::kGaps);
  if (capture_) capture_->AddAdc(b);
  frames_.clear();
  proc_->Process(b, &frames_);
  if (track_) rig::SetPositions(*track_, &frames_);
  if (targets_) targets_->Offer(frames_);  // copied; the chain runs in its thread
  texts_.resize(frames_.size());
  lines_.clear();
  for (size_t k = 0; k < frames_.size(); ++k) {
    const rig::TensorFrame& f = frames_[k];
    if (!t0_) t0_ = f.mono_ns;
    window_->Feed(f.raw, (f.mono_ns - *t0_) / 1e9, f.head_temp_C);
    texts_[k].clear();
    rig::AppendTensorLine(f, *t0_, &texts_[k]);
    lines_.push_back({LineClass::kTensor, f.utc_ns, texts_[k], &f});
  }
  if (!frames_.empty() && frames_.back().head_temp_C) ShowTemperature(frames_.back());
  board_.Add(Counter::kTensors, frames_.size());
  out_.Publish(lines_);  // one lock and one wake-up of each output per block
}

// STATUS's temperature member, from a block's last frame (once per block).
void Daemon::ShowTemperature(const rig::TensorFrame& f) {
  rig::TemperatureReport t{.source = cfg_.temperature_source,
                           .heads_C = *f.head_temp_C,
                           .temp_C = *f.temp_C,
                           .out_of_range = f.temp_out_of_range,
                           .predicted_error_nT = f.temp_error_nT};
  if (f.temp_out_of_range) {
    const auto& [lo, hi] = *proc_->temperature_range();
    const rig::TemperatureInputs& in = cfg_.rig.temperature;
    char b[240];
    if (f.temp_error_nT) {
      std::snprintf(b, sizeof b,
                    "heads at %.1f %.1f %.1f %.1f °C: outside the calibrated range "
                    "%.1f..%.1f °C, where the temperature model's predicted error is "
                    "%.2f nT (limit %.2f nT)",
                    t.heads_C[0], t.heads_C[1], t.heads_C[2], t.heads_C[3], lo, hi,
                    *f.temp_error_nT, in.max_predicted_error_nT);
    } else {
      std::snprintf(b, sizeof b,
                    "heads at %.1f %.1f %.1f %.1f °C: outside the calibrated range with "
                    "its margin, %.1f..%.1f °C",
                    t.heads_C[0], t.heads_C[1], t.heads_C[2], t.heads_C[3],
                    lo - in.margin_C, hi + in.margin_C);
    }
    t.warning = b;
  }
  board_.SetTemperature(t);
}

bool Daemon::DrainReadings() {
  bool any = false;
  while (std::optional<drivers::tmi::TmiReading> r = devices_->PopReading()) {
    any = true;
    board_.Add(Counter::kTmi);
    window_->FeedTmi(r->field_nT, r->at.mono_ns / 1e9);
    rig::TmiReport rep{
        .utc_ns = r->at.utc_ns, .field_nT = r->field_nT, .quality = r->quality};
    if (t0_) rep.t = (r->at.mono_ns - *t0_) / 1e9;
    out_.Publish(LineClass::kTmi, r->at.utc_ns, rig::TmiLine(rep));
    CaptureReading(*r);
  }
  // What was no reading goes out as TMI lines with why, as replay shows them.
  while (std::optional<drivers::tmi::TmiRejected> r = devices_->PopRejected()) {
    any = true;
    rig::TmiReport rep{.utc_ns = r->at.utc_ns, .reading = false, .dropped = r->why};
    if (t0_) rep.t = (r->at.mono_ns - *t0_) / 1e9;
    out_.Publish(LineClass::kTmi, r->at.utc_ns, rig::TmiLine(rep));
    if (capture_) capture_->Add(capture::TmiRejectedRecord(r->at, r->what, r->why));
  }
  return any;
}

// The receiver's reports: into the capture and the track, in the order the
// blocks see them, so a replay of the capture gives the same positions.
bool Daemon::DrainGnss() {
  bool any = false;
  while (std::optional<drivers::gnss::Tpv> t = devices_->PopTpv()) {
    any = true;
    if (capture_) capture_->Add(capture::GnssRecord(*t));
    if (!track_) continue;
    track_->Add(*t);
    if (targets_) targets_->OfferFix(*t);
    last_tpv_ = *t;
    if (t->mode >= 2) last_fix_ = *t;
  }
  return any;
}

// A position track when the receiver reports (not "none"), with its stale_s.
void Daemon::NewTrack() {
  track_.reset();
  last_tpv_.reset();
  last_fix_.reset();
  if (devices_->gnss_link().reports)
    track_.emplace(
        rig::PositionTrackOptions{.stale_s = cfg_.gnss_stale_s,
                                  .heading_offset_deg = cfg_.gnss_heading_offset_deg});
}

// STATUS's gnss member, and a log line when its state changes.
void Daemon::ShowGnss() {
  if (!track_) return;
  const GnssLink link = devices_->gnss_link();
  const int64_t now = drivers::Timestamp::Now().utc_ns;
  rig::GnssReport g{.driver = cfg_.gnss_driver,
                    .age_s = drivers::gnss::kNaN,
                    .latency_s = drivers::gnss::kNaN,
                    .reports = link.counters.reports,
                    .reconnects = link.counters.reconnects};
  if (last_tpv_) {
    g.fix = last_tpv_->mode >= 2 ? last_tpv_->mode : 0;
    g.latency_s = (last_tpv_->at.utc_ns - last_tpv_->utc_ns) / 1e9;
    g.satellites = last_tpv_->satellites;
  }
  if (last_fix_) g.age_s = (now - last_fix_->utc_ns) / 1e9;
  if (link.state == drivers::gnss::GnssState::kDisconnected) {
    g.state = "disconnected: " + link.why;
  } else if (!last_tpv_ || last_tpv_->mode < 2) {
    g.state = "no_fix";
  } else if (g.age_s > cfg_.gnss_stale_s || g.latency_s > cfg_.gnss_stale_s) {
    g.state = "stale";
  } else {
    g.state = "ok";
  }
  if (g.state != gnss_state_) {
    if (g.state == "ok") {
      spdlog::info("gnss: ok ({}-D fix)", g.fix);
    } else {
      spdlog::warn("gnss: {}", g.state);
    }
    gnss_state_ = g.state;
  }
  board_.SetGnss(g);
}

// STATUS's clock member; an unsynchronised clock is logged once per episode.
void Daemon::ShowClock() {
  const rig::ClockReport c = ReadClockStatus();
  if (!c.warning.empty() && !clock_warned_) spdlog::warn("{}", c.warning);
  if (c.warning.empty() && clock_warned_)
    spdlog::info("the system clock is synchronised");
  clock_warned_ = !c.warning.empty();
  board_.SetClock(c);
}

void Daemon::CaptureReading(const drivers::tmi::TmiReading& r) {
  if (!capture_) return;
  // As received, so it replays through the same parser; an instrument with no
  // text (Modbus) gives the reading itself.
  capture_->Add(!r.line.empty() ? capture::TmiLineRecord(r.at, r.line)
                                : capture::TmiReadingRecord(
                                      r.at, {r.field_nT, r.quality, r.device_time}));
}

bool Daemon::DrainMailbox() {
  records_.Take(&recorded_);
  for (const capture::Record& r : recorded_) {
    if (capture_) capture_->Add(r);
  }
  mailbox_.Take(&posted_);
  const int64_t now = drivers::Timestamp::Now().utc_ns;
  for (const auto& [cls, json] : posted_) out_.Publish(cls, now, json);
  return !posted_.empty() || !recorded_.empty();
}

void Daemon::Reload(bool by_signal) {
  if (by_signal) sd_notify(0, "RELOADING=1");
  ConfigCheck again = CheckConfig(config_path_);
  if (!again.ok()) {
    for (const std::string& p : again.problems) spdlog::error("reload refused: {}", p);
  } else {
    if (by_signal) {
      Reopen(again.config);
      StartSession(again.config);
    }
    ApplyCalibration(again.config, true);
  }
  if (by_signal) sd_notify(0, "READY=1");
}

// A reload that changes a device's settings reopens that device only; the
// other keeps streaming. A device that fails to reopen keeps its old settings.
// Live keys take effect here, next-session keys reach the next session, and
// restart-only keys keep their running value; each change is logged.
void Daemon::Reopen(const Config& next) {
  const ReloadPlan plan = PlanReload(cfg_, next);
  LogReload(plan);
  if (plan.reopen_tmi) {
    if (Status s = devices_->ReopenTmi(next); !s) {
      spdlog::error("reload: the magnetometer keeps its settings: {}", s.error());
    } else {
      TakeSections(devices_->config(), kTmiSections, &cfg_);
      spdlog::info("reload: the magnetometer was reopened ({})", devices_->tmi_name());
    }
  }
  if (plan.reopen_gnss) ReopenGnss(next);
  bool new_processor = false;
  if (plan.reopen_adc) {
    if (Status s = devices_->ReopenAdc(next); !s) {
      spdlog::error("reload: the card keeps its settings: {}", s.error());
    } else {
      TakeSections(devices_->config(), kAdcSections, &cfg_);
      new_processor = true;
      spdlog::info("reload: the card was reopened ({})", devices_->adc_name());
    }
  }
  const Config before = cfg_;
  TakeReloadedKeys(plan, next, &cfg_);
  if (cfg_.log_level != before.log_level)
    spdlog::set_level(spdlog::level::from_str(cfg_.log_level));
  if (new_processor || cfg_.output_rate_hz != before.output_rate_hz) {
    proc_.emplace(cfg_.rig, Decimation(cfg_));  // between two blocks
    ApplyCalibration(cfg_, false);
  }
  if (plan.restart_targets) {  // a new chain with the new options, from here on
    targets_.reset();
    for (const KeyChange& c : plan.changes) {
      if (c.key.rfind("targets.", 0) != 0) continue;
      const formats::Key<Config>* k = ConfigKeys().Find(c.key);
      k->set(&cfg_, k->get(next));
    }
    if (cfg_.targets_enabled) {
      std::string id;
      if (auto cal = ActiveCalibration(cfg_, &id)) StartTargets(cal->cal);
    }
  }
}

// The receiver reopened with next's [gnss]; the track starts afresh (its
// stale_s may have changed, and the old fixes were another receiver's).
void Daemon::ReopenGnss(const Config& next) {
  if (Status s = devices_->ReopenGnss(next); !s) {
    spdlog::error("reload: the receiver keeps its settings: {}", s.error());
    return;
  }
  TakeSections(devices_->config(), kGnssSections, &cfg_);
  NewTrack();
  spdlog::info("reload: the receiver was reopened ({})", devices_->gnss_name());
}

void Daemon::ApplyCalibration(const Config& c, bool announce) {
  std::string id;
  auto cal = ActiveCalibration(c, &id);
  if (!cal || id == proc_->calibration_id()) return;
  proc_->SetCalibration(cal->cal, id);  // between two frames
  board_.SetCalibration(id);
  calibration_json_ = formats::FormatCalibrationJson(*cal);
  out_.SetCalibration(id, calibration_json_);  // before its frames
  if (cfg_.targets_enabled && !targets_) StartTargets(cal->cal);
  if (!announce) return;
  out_.Publish(LineClass::kCalibration, drivers::Timestamp::Now().utc_ns,
               rig::CalibrationLine(id, calib::MethodName(cal->cal.method),
                                    cal->cal.quality.pass, cal->cal.fit.tmi_rmse_nT));
  spdlog::info("calibration {} now in force", id);
}

void Daemon::UseCalibration(const calib::Calibration& cal, std::string id) {
  board_.SetCalibration(id);
  proc_->SetCalibration(cal, std::move(id));
  if (cfg_.targets_enabled && !targets_) StartTargets(cal);
}

// The chain's floor is the calibration's noise per sensor (where it has one for
// every sensor; else a running median of μ), its geometry the rig's.
void Daemon::StartTargets(const calib::Calibration& cal) {
  TargetFinder::Options o;
  o.chain = cfg_.targets;
  o.chain.baseline_m = cfg_.rig.baseline_m;
  o.chain.noise_nT.reset();
  std::array<double, 4> noise{};
  bool all = true;
  for (int n = 0; n < 4; ++n) {
    all = all && cal.sensors[n].noise_nT.has_value();
    noise[n] = cal.sensors[n].noise_nT.value_or(0);
  }
  if (all) o.chain.noise_nT = noise;
  o.height_m = cfg_.height_m;
  if (track_) o.track = track_->options();
  targets_ = std::make_unique<TargetFinder>(
      o, &board_, [this](std::string line) { mailbox_.Post(LineClass::kTarget, line); });
  spdlog::info("targets: the live chain runs (threshold {} σ, window {} m)",
               o.chain.threshold_sigma, o.chain.window_m);
}

void Daemon::Beat() {
  const auto now = std::chrono::steady_clock::now();
  if (now - last_beat_ < std::chrono::milliseconds(200)) return;
  last_beat_ = now;
  if (start_asked_.exchange(false)) StartSessionNow();
  board_.SetSession(sessions_->state());
  devices_->HoldSurvey(sessions_->running());
  if (capture_) board_.SetOutput("capture", capture_->Health());
  ShowGnss();
  ShowClock();
  if (now - last_status_ >= kStatusEvery) {  // for outputs that retain it (MQTT)
    last_status_ = now;
    out_.Publish(LineClass::kStatus, drivers::Timestamp::Now().utc_ns,
                 rig::StatusLine(board_.Report(), {}));
  }
  sd_notifyf(0, "WATCHDOG=1\nSTATUS=streaming: %llu frames, %llu gaps, %zu clients",
             static_cast<unsigned long long>(board_.Get(Counter::kFrames)),
             static_cast<unsigned long long>(board_.Get(Counter::kGaps)),
             stream_ ? stream_->server().clients() : size_t{0});
}

void Daemon::Shutdown() {
  sd_notify(0, "STOPPING=1");
  sessions_->Stop();  // its postures so far stay on disk; it resumes on restart
  devices_->Stop();
  if (targets_) {  // the candidates the rig had not yet left behind, fitted now
    targets_->Finish();
    DrainMailbox();  // their TARGET lines reach every output before it closes
  }
  capture_.reset();  // flushes
  spdlog::info("stopped: {} frames, {} tensors", board_.Get(Counter::kFrames),
               board_.Get(Counter::kTensors));
}

}  // namespace tensorcal::daemon
