// tensorcald: the rig daemon.
#include "daemon/daemon.h"

#include <spdlog/spdlog.h>
#include <systemd/sd-daemon.h>

#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <mutex>
#include <nlohmann/json.hpp>
#include <thread>

#include "capture/capture.h"
#include "capture/replay.h"
#include "daemon/config.h"
#include "daemon/pipeline.h"
#include "daemon/session.h"
#include "daemon/spsc_queue.h"
#include "daemon/stream_server.h"
#include "drivers/adc/sim_adc.h"
#include "drivers/platform/sim_platform.h"
#include "drivers/tmi/modbus_tmi.h"
#include "drivers/tmi/sim_tmi.h"
#include "formats/calibration_json.h"
#include "formats/stream_json.h"

namespace tensorcal::daemon {

volatile std::sig_atomic_t Daemon::stop_ = 0;
volatile std::sig_atomic_t Daemon::reload_ = 0;

namespace {

namespace fs = std::filesystem;
namespace adc = drivers::adc;
namespace tmi = drivers::tmi;
namespace platform = drivers::platform;

// Everything the devices of a config need, opened; errors name the device.
struct Rig {
  std::unique_ptr<platform::SimPlatform>
      sim_platform;                               // driver = "sim": a Modbus server here
  std::unique_ptr<tmi::SimTmi> sim_tmi;           // driver = "sim": a pty here
  std::shared_ptr<capture::Recording> recording;  // driver = "replay"
  std::unique_ptr<adc::AdcDevice> adc;
  std::unique_ptr<tmi::TmiSource> tmi;
};

// Opens the card of the config into r->adc (r's simulators and recording must
// be set up already).
Status OpenAdc(const Config& c, Rig* rp) {
  Rig& r = *rp;
  if (c.adc_driver == "usb") {
    auto d = adc::OpenUsbAdc(c.adc);
    if (!d) return Error(d.error());
    r.adc = std::move(*d);
  } else if (c.adc_driver == "sim") {
    adc::SimAdcOptions so;
    so.adc = c.adc;
    so.nt_per_v = c.rig.nt_per_v;
    so.unplug_at_s = c.sim_unplug_at_s;
    so.unplug_for_s = c.sim_unplug_for_s;
    so.scenario.baseline_m = c.rig.baseline_m;
    if (r.sim_platform) {  // the simulated card sees the simulated platform turn
      platform::SimPlatform* p = r.sim_platform.get();
      so.attitude = [p](double) {
        const calib::Vec3 a = p->attitude() * calib::kDeg;
        return calib::AttitudeMatrix(a.x(), a.y(), a.z());
      };
    }
    r.adc = adc::MakeSimAdc(so);
  } else {
    r.adc = capture::MakeReplayAdc(r.recording, true);
  }
  return Status::Ok();
}

// Opens the magnetometer of the config into r->tmi.
Status OpenTmi(const Config& c, Rig* rp) {
  Rig& r = *rp;
  if (c.tmi_driver == "sim") {
    tmi::SimTmiOptions so;
    so.rate_hz = 10;
    so.garbage_fraction = c.sim_tmi_garbage;
    auto sim = tmi::SimTmi::Create(so);
    if (!sim) return Error(sim.error());
    r.sim_tmi = std::move(*sim);
    r.sim_tmi->Start();
    tmi::SerialOptions o = c.tmi_serial;
    o.device = r.sim_tmi->slave_path();
    auto t = tmi::OpenSerialTmi(o);
    if (!t) return Error(t.error());
    r.tmi = std::move(*t);
  } else if (c.tmi_driver == "serial") {
    auto t = tmi::OpenSerialTmi(c.tmi_serial);
    if (!t) return Error(t.error());
    r.tmi = std::move(*t);
  } else if (c.tmi_driver == "modbus") {
    auto t = tmi::OpenModbusTmi(c.tmi_modbus);
    if (!t) return Error(t.error());
    r.tmi = std::move(*t);
  } else {
    r.tmi = capture::MakeReplayTmi(r.recording, true, c.tmi_serial.parser);
  }
  return Status::Ok();
}

Result<Rig> OpenRig(const Config& c) {
  Rig r;
  if (c.adc_driver == "replay" || c.tmi_driver == "replay") {
    auto rec = capture::Recording::Load(c.replay_capture);
    if (!rec) return Error(rec.error());
    r.recording = *rec;
  }
  if (c.platform_driver == "sim") {
    platform::SimPlatformOptions so;
    so.listen = c.platform.endpoint;
    so.rate_deg_s = 360;
    so.settle_s = 0.05;
    so.silent_after_s = c.sim_platform_silent_after_s;  // fault injection
    so.silent_for_s = c.sim_platform_silent_for_s;
    auto sim = platform::SimPlatform::Create(so);
    if (!sim) return Error(sim.error());
    r.sim_platform = std::move(*sim);
    r.sim_platform->Start();
  }
  if (Status s = OpenAdc(c, &r); !s) return Error(s.error());
  if (Status s = OpenTmi(c, &r); !s) return Error(s.error());
  return r;
}

// A platform driver for a session (each session has its own connection).
Result<std::unique_ptr<platform::Platform>> OpenPlatform(const Config& c, const Rig& rig,
                                                         PostureWindow* w) {
  if (c.platform_driver == "sim" || c.platform_driver == "modbus") {
    platform::PlatformOptions o = c.platform;
    if (rig.sim_platform)
      o.endpoint = "tcp://127.0.0.1:" + std::to_string(rig.sim_platform->port());
    return platform::OpenModbusPlatform(o);
  }
  if (c.platform_driver == "manual") {
    return platform::MakeManualPlatform(
        &w->stillness(), [](const std::string& say) { spdlog::warn("{}", say); });
  }
  return capture::MakeReplayPlatform(rig.recording);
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

std::string CalibrationLine(const std::string& id, const formats::CalibrationFile& f) {
  nlohmann::ordered_json j;
  j["class"] = "CALIBRATION";
  j["id"] = id;
  j["method"] = std::string(calib::MethodName(f.cal.method));
  j["verdict"] = f.cal.quality.pass ? "pass" : "fail";
  j["tmi_rmse_nT"] = f.cal.fit.tmi_rmse_nT;
  return j.dump();
}

// One line per changed key: what the reload does with it.
void LogReload(const std::vector<KeyChange>& changes) {
  for (const KeyChange& c : changes) {
    const char* what = c.reload == formats::Reload::kLive     ? "in effect now"
                       : c.reload == formats::Reload::kReopen ? "its device is reopened"
                       : c.reload == formats::Reload::kNextSession
                           ? "in effect from the next session"
                           : "needs a restart; the running value stays";
    if (c.needs_restart) {
      spdlog::warn("reload: {}: {} -> {}: {}", c.key, c.from, c.to, what);
    } else {
      spdlog::info("reload: {}: {} -> {}: {}", c.key, c.from, c.to, what);
    }
  }
}

struct Counters {
  std::atomic<uint64_t> frames{0}, blocks{0}, gaps{0}, queue_drops{0}, tensors{0}, tmi{0};
  std::atomic<uint64_t> tmi_garbage{0}, tmi_low_quality{0}, adc_unplugs{0},
      device_errors{0};
};

}  // namespace

int Daemon::Run() {
  ConfigCheck check = CheckConfig(config_path_);
  if (!check.ok()) {
    for (const std::string& p : check.problems) spdlog::error("{}", p);
    return 1;
  }
  Config cfg = check.config;
  spdlog::set_level(spdlog::level::from_str(cfg.log_level));
  std::error_code ec;
  for (const char* sub : {"captures", "calibrations", "sessions"}) {
    fs::create_directories(fs::path(cfg.state_dir) / sub, ec);
    if (ec) {
      spdlog::error("{}: cannot create {}: {}", cfg.state_dir, sub, ec.message());
      return 1;
    }
  }
  Result<Rig> rig = OpenRig(cfg);
  if (!rig) {
    spdlog::error("{}", rig.error());
    return 1;
  }
  Counters count;
  std::string cal_id;
  const int decimate =
      std::max(1, static_cast<int>(cfg.adc.rate_hz / cfg.output_rate_hz));
  Processor proc(cfg.rig, decimate);
  if (auto cal = ActiveCalibration(cfg, &cal_id)) proc.SetCalibration(cal->cal, cal_id);
  // The id for STATUS, which the stream thread reads while the loop may swap it.
  std::mutex status_mu;
  std::string status_cal = cal_id, status_session = "idle";
  std::string status_adc = rig->adc->name(), status_tmi = rig->tmi->name();
  std::string status_adc_state = "ok", status_tmi_state = "ok";  // or the last fault
  auto device_state = [&](std::string* which, const std::string& state) {
    std::lock_guard<std::mutex> l(status_mu);
    *which = state;
  };

  StreamOptions so;
  so.listen = cfg.listen;
  so.client_queue = static_cast<size_t>(cfg.client_queue);
  so.version_line =
      R"({"class":"VERSION","release":"tensorcal )" TENSORCAL_VERSION R"(","proto":1})";
  // Set once the server is up; its thread may ask for STATUS before that.
  std::atomic<StreamServer*> stream_ptr{nullptr};
  auto stream = StreamServer::Start(so, [&] {
    nlohmann::ordered_json s;
    {
      std::lock_guard<std::mutex> l(status_mu);
      s["session"] = status_session;
    }
    {
      std::lock_guard<std::mutex> l(status_mu);
      s["calibration"] = status_cal;
    }
    {
      std::lock_guard<std::mutex> l(status_mu);
      s["devices"] = {{"adc", {{"name", status_adc}, {"state", status_adc_state}}},
                      {"tmi", {{"name", status_tmi}, {"state", status_tmi_state}}}};
    }
    s["counters"] = {
        {"frames", count.frames.load()},
        {"gaps", count.gaps.load()},
        {"tmi_garbage", count.tmi_garbage.load()},
        {"tmi_low_quality", count.tmi_low_quality.load()},
        {"adc_unplugs", count.adc_unplugs.load()},
        {"device_errors", count.device_errors.load()},
        {"stream_dropped", stream_ptr.load() ? stream_ptr.load()->dropped() : 0},
        {"queue_drops", count.queue_drops.load()},
        {"tensors", count.tensors.load()},
        {"tmi", count.tmi.load()}};
    return s.dump();
  });
  if (!stream) {
    spdlog::error("{}", stream.error());
    return 1;
  }
  stream_ptr = stream->get();
  spdlog::info("stream on {} (port {})", cfg.listen, (*stream)->port());

  PostureWindow window({static_cast<size_t>(std::max(10.0, cfg.output_rate_hz * 0.5)),
                        cfg.still_sd_nT, cfg.still_hold_s});
  std::atomic<bool> activated{false};
  std::unique_ptr<SessionRunner> runner;
  std::unique_ptr<capture::CaptureWriter> cap;
  auto maybe_start_session = [&](const Config& c) {
    if (!SessionRunner::Pending(c) ||
        (runner && runner->state().rfind("running", 0) == 0))
      return;
    auto p = OpenPlatform(c, *rig, &window);
    if (!p) {
      spdlog::error("session {}: {}", c.session, p.error());
      return;
    }
    runner.reset();
    runner = std::make_unique<SessionRunner>(
        c, &window, std::move(*p), cap ? cap->path() : "",
        SessionRunner::Hooks{[&](const std::string& l) { (*stream)->Publish(l); },
                             [&] { activated = true; }});
    runner->Start();
    spdlog::info("session {} started (plan {})", c.session, c.plan);
    sd_notifyf(0, "STATUS=calibration session %s running", c.session.c_str());
  };
  auto open_capture = [&] {
    cap.reset();
    const std::string name = "capture-" + formats::NowIso8601() + ".tcap";
    nlohmann::ordered_json h;
    h["format"] = "tensorcal-capture/1";
    h["rig"] = nlohmann::json::parse(cfg.rig.ToJson());
    h["devices"] = {{"adc", rig->adc->name()}, {"tmi", rig->tmi->name()}};
    auto w = capture::CaptureWriter::Create(
        (fs::path(cfg.state_dir) / "captures" / name).string(), h.dump());
    if (!w) {
      spdlog::error("{}", w.error());
      return;
    }
    cap = std::move(*w);
    spdlog::info("capture {}", cap->path());
  };
  if (cfg.capture) open_capture();
  auto capture_opened = std::chrono::steady_clock::now();

  if (Status s = rig->adc->Start(); !s) {
    spdlog::error("{}", s.error());
    return 1;
  }
  SpscQueue<adc::AdcBlock> blocks(512);
  SpscQueue<tmi::TmiReading> readings(512);
  std::atomic<bool> adc_running{true}, tmi_running{true};
  std::atomic<bool> adc_reopened{false};  // mark a gap on the first block after a reopen
  auto adc_loop = [&] {
    std::vector<adc::AdcBlock> got;
    std::vector<adc::AdcEvent> events;
    while (adc_running) {
      got.clear();
      events.clear();
      if (Status s = rig->adc->Poll(20, &got, &events); !s) {
        ++count.device_errors;
        spdlog::error("{}", s.error());
        device_state(&status_adc_state, "error: " + s.error());
      }
      for (const adc::AdcEvent& e : events) {
        if (e.kind == adc::AdcEvent::Kind::kUnplugged) {
          ++count.adc_unplugs;
          device_state(&status_adc_state, "unplugged");
        } else if (e.kind == adc::AdcEvent::Kind::kReconnected) {
          device_state(&status_adc_state, "ok");
        }
        spdlog::warn("{}", e.detail);
      }
      for (adc::AdcBlock& b : got) {
        if (adc_reopened.exchange(false)) {
          b.gap_before = true;
          b.gap_reason = "the card was reopened by a reload";
        }
        if (!blocks.Push(std::move(b)))
          ++count.queue_drops;  // the processing loop fell behind
      }
    }
  };
  auto tmi_loop = [&] {
    std::vector<tmi::TmiReading> got;
    while (tmi_running) {
      got.clear();
      const Status s = rig->tmi->Poll(100, &got);
      count.tmi_garbage = rig->tmi->counters().garbage + rig->tmi->counters().overlong;
      count.tmi_low_quality = rig->tmi->counters().low_quality;
      if (!s) {
        ++count.device_errors;
        spdlog::error("{}", s.error());
        device_state(&status_tmi_state, "error: " + s.error());
        std::this_thread::sleep_for(std::chrono::milliseconds(500));
      } else if (!got.empty()) {
        device_state(&status_tmi_state, "ok");
      }
      for (tmi::TmiReading& r : got) {
        if (!readings.Push(std::move(r))) ++count.queue_drops;
      }
    }
  };
  std::thread adc_thread(adc_loop), tmi_thread(tmi_loop);
  // A reload that changes a device's settings reopens that device only; the
  // other keeps streaming. A device that fails to reopen keeps its old settings.
  auto reopen = [&](const Config& next) {
    const std::vector<KeyChange> changes = DiffConfigs(cfg, next);
    LogReload(changes);
    if (Reopens(changes, "tmi")) {
      tmi_running = false;
      tmi_thread.join();
      Rig fresh;
      fresh.recording = rig->recording;
      if (Status st = OpenTmi(next, &fresh); !st) {
        spdlog::error("reload: the magnetometer keeps its settings: {}", st.error());
      } else {
        rig->tmi = std::move(fresh.tmi);
        rig->sim_tmi = std::move(fresh.sim_tmi);
        cfg.tmi_driver = next.tmi_driver;
        cfg.tmi_serial = next.tmi_serial;
        cfg.tmi_modbus = next.tmi_modbus;
        cfg.sim_tmi_garbage = next.sim_tmi_garbage;
        spdlog::info("reload: the magnetometer was reopened ({})", rig->tmi->name());
        std::lock_guard<std::mutex> l(status_mu);
        status_tmi = rig->tmi->name();
      }
      tmi_running = true;
      tmi_thread = std::thread(tmi_loop);
    }
    if (Reopens(changes, "adc")) {
      adc_running = false;
      adc_thread.join();
      (void)rig->adc->Stop();
      Rig fresh;
      fresh.recording = rig->recording;
      fresh.sim_platform =
          std::move(rig->sim_platform);  // the card's simulator follows it
      Status st = OpenAdc(next, &fresh);
      rig->sim_platform = std::move(fresh.sim_platform);
      if (st) st = fresh.adc->Start();
      if (!st) {
        spdlog::error("reload: the card keeps its settings: {}", st.error());
        (void)rig->adc->Start();
      } else {
        rig->adc = std::move(fresh.adc);
        cfg.adc_driver = next.adc_driver;
        cfg.adc = next.adc;
        cfg.rig = next.rig;
        cfg.replay_capture = next.replay_capture;
        cfg.sim_unplug_at_s = next.sim_unplug_at_s;
        cfg.sim_unplug_for_s = next.sim_unplug_for_s;
        proc = Processor(
            cfg.rig, std::max(1, static_cast<int>(cfg.adc.rate_hz / cfg.output_rate_hz)));
        std::string id;
        if (auto cal = ActiveCalibration(cfg, &id)) proc.SetCalibration(cal->cal, id);
        spdlog::info("reload: the card was reopened ({})", rig->adc->name());
        std::lock_guard<std::mutex> l(status_mu);
        status_adc = rig->adc->name();
      }
      adc_reopened = true;
      adc_running = true;
      adc_thread = std::thread(adc_loop);
    }
    // Keys in effect at once (config.cc: Reload::kLive).
    if (next.output_rate_hz != cfg.output_rate_hz) {
      cfg.output_rate_hz = next.output_rate_hz;
      std::string id = proc.calibration_id();
      proc = Processor(
          cfg.rig, std::max(1, static_cast<int>(cfg.adc.rate_hz / cfg.output_rate_hz)));
      if (auto cal = ActiveCalibration(cfg, &id)) proc.SetCalibration(cal->cal, id);
    }
    if (next.log_level != cfg.log_level) {
      cfg.log_level = next.log_level;
      spdlog::set_level(spdlog::level::from_str(cfg.log_level));
    }
  };

  sd_notify(0, "READY=1\nSTATUS=streaming");
  maybe_start_session(cfg);
  spdlog::info("ready: {} → {} frames/s, output {} Hz", rig->adc->name(), cfg.adc.rate_hz,
               cfg.output_rate_hz);
  std::vector<TensorFrame> frames;
  std::vector<std::string> lines;
  // The file sink: the stream's TENSOR lines for the survey log, rotated by size.
  std::FILE* sink = nullptr;
  auto open_sink = [&] {
    if (cfg.stream_file.empty()) return;
    sink = std::fopen(cfg.stream_file.c_str(), "a");
    if (!sink)
      spdlog::error("{}: cannot open the stream file: {}", cfg.stream_file,
                    std::strerror(errno));
  };
  open_sink();
  std::optional<int64_t> t0;
  auto last_beat = std::chrono::steady_clock::now();
  while (!stop_) {
    bool idle = true;
    while (std::optional<adc::AdcBlock> b = blocks.Pop()) {
      idle = false;
      ++count.blocks;
      count.frames += b->frames();
      if (b->gap_before) ++count.gaps;
      if (cap) cap->AddAdc(*b);
      frames.clear();
      lines.clear();
      proc.Process(*b, &frames);
      for (const TensorFrame& f : frames) {
        if (!t0) t0 = f.mono_ns;
        window.Feed(f.raw, (f.mono_ns - *t0) / 1e9);
        lines.push_back(TensorLineOf(f, *t0));
        ++count.tensors;
      }
      (*stream)->Publish(lines);  // one lock and one wake-up per block
      if (sink) {
        for (const std::string& l : lines) {
          std::fputs(l.c_str(), sink);
          std::fputc('\n', sink);
        }
      }
    }
    while (std::optional<tmi::TmiReading> r = readings.Pop()) {
      idle = false;
      ++count.tmi;
      window.FeedTmi(r->field_nT, r->at.mono_ns / 1e9);
      char line[160];
      std::snprintf(line, sizeof line,
                    R"({"class":"TMI","time":"%s","field":%.3f,"quality":%d})",
                    formats::IsoTime(r->at.utc_ns).c_str(), r->field_nT, r->quality);
      (*stream)->Publish(line);
      if (cap) {
        if (!r->line.empty()) {
          cap->AddTmiLine(r->at,
                          r->line);  // as received: replays through the same parser
        } else {  // an instrument with no text (Modbus): the reading itself
          char text[96];
          std::snprintf(text, sizeof text, R"({"tmi":%.3f,"quality":%d})", r->field_nT,
                        r->quality);
          cap->AddEvent(r->at, text);
        }
      }
    }
    if (sink) {
      std::fflush(sink);
      if (std::ftell(sink) > cfg.stream_file_rotate_mb * 1e6) {
        std::fclose(sink);
        fs::rename(cfg.stream_file, cfg.stream_file + "." + formats::NowIso8601(), ec);
        open_sink();
      }
    }
    if (cap) {
      if (Status s = cap->MaybeFlush(); !s) spdlog::error("{}", s.error());
      const bool big = cap->bytes_written() > cfg.capture_rotate_mb * 1e6;
      const bool old = std::chrono::steady_clock::now() - capture_opened >
                       std::chrono::duration<double>(cfg.capture_rotate_h * 3600);
      if (big || old) {
        open_capture();
        capture_opened = std::chrono::steady_clock::now();
      }
    }
    if (reload_ || activated) {
      const bool by_signal = reload_;
      reload_ = 0;
      activated = false;
      if (by_signal) sd_notify(0, "RELOADING=1");
      ConfigCheck again = CheckConfig(config_path_);
      if (!again.ok()) {
        for (const std::string& p : again.problems)
          spdlog::error("reload refused: {}", p);
      } else {
        if (by_signal) {
          reopen(again.config);
          maybe_start_session(again.config);
        }
        std::string id;
        if (auto cal = ActiveCalibration(again.config, &id);
            cal && id != proc.calibration_id()) {
          proc.SetCalibration(cal->cal, id);  // between two frames
          {
            std::lock_guard<std::mutex> l(status_mu);
            status_cal = id;
          }
          (*stream)->Publish(CalibrationLine(id, *cal));
          spdlog::info("calibration {} now in force", id);
        }
      }
      if (by_signal) sd_notify(0, "READY=1");
    }
    const auto now = std::chrono::steady_clock::now();
    if (now - last_beat > std::chrono::milliseconds(200)) {
      last_beat = now;
      if (runner) {
        std::lock_guard<std::mutex> l(status_mu);
        status_session = runner->state();
      }
      sd_notifyf(0, "WATCHDOG=1\nSTATUS=streaming: %llu frames, %llu gaps, %zu clients",
                 static_cast<unsigned long long>(count.frames.load()),
                 static_cast<unsigned long long>(count.gaps.load()),
                 (*stream)->clients());
    }
    if (idle) std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  sd_notify(0, "STOPPING=1");
  if (runner) runner->Stop();  // its postures so far stay on disk; it resumes on restart
  adc_running = false;
  tmi_running = false;
  adc_thread.join();
  tmi_thread.join();
  (void)rig->adc->Stop();
  if (cap) {
    if (Status s = cap->Flush(); !s) spdlog::error("{}", s.error());
  }
  if (sink) std::fclose(sink);
  spdlog::info("stopped: {} frames, {} tensors", count.frames.load(),
               count.tensors.load());
  return 0;
}

}  // namespace tensorcal::daemon
