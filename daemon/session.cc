// Calibration sessions: plan, sample, calibrate, activate.
#include "daemon/session.h"

#include <fcntl.h>
#include <spdlog/spdlog.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "calib/calibrate.h"
#include "formats/atomic_file.h"
#include "formats/calibration_json.h"
#include "formats/posture_csv.h"
#include "report/report.h"
#include "rig/lines.h"
#include "sim/scenario.h"

namespace tensorcal::daemon {
namespace {

namespace fs = std::filesystem;
using calib::Vec3;

// One line appended, every step checked (a full disk shows at write or close).
Status AppendLine(const std::string& path, const std::string& line) {
  const int fd = open(path.c_str(), O_WRONLY | O_APPEND | O_CREAT | O_CLOEXEC, 0644);
  if (fd < 0) return Error(path + ": cannot open: " + std::strerror(errno));
  const std::string text = line + "\n";
  const ssize_t n = write(fd, text.data(), text.size());
  const int write_errno = errno;
  if (close(fd) != 0 && n == static_cast<ssize_t>(text.size()))
    return Error(path + ": write failed: " + std::strerror(errno));
  if (n != static_cast<ssize_t>(text.size()))
    return Error(
        path + ": write failed: " + (n < 0 ? std::strerror(write_errno) : "short write"));
  return Status::Ok();
}

std::vector<sim::PlanStep> PlanSteps(const std::string& plan) {
  if (plan == "paper") return sim::PaperPlan();
  if (plan == "sweeps") {
    return {{sim::PlanStep::Kind::kSweep, 'x', 20, 18, Vec3::Zero()},
            {sim::PlanStep::Kind::kSweep, 'y', 20, 18, Vec3::Zero()},
            {sim::PlanStep::Kind::kSweep, 'z', 20, 18, Vec3::Zero()}};
  }
  if (plan.rfind("random:", 0) == 0) {
    return {{sim::PlanStep::Kind::kRandom, 'z', 0,
             std::max(1, std::atoi(plan.c_str() + 7)), Vec3::Zero()}};
  }
  return sim::ExperimentPlan();
}

uint64_t Seed(const std::string& s) {
  uint64_t h = 1469598103934665603ull;
  for (unsigned char c : s) h = (h ^ c) * 1099511628211ull;
  return h;
}

}  // namespace

void PostureWindow::Feed(const calib::PostureVectors& raw, double t,
                         const std::optional<std::array<double, calib::kSensors>>& head) {
  Vec3 centre = Vec3::Zero();
  for (const Vec3& v : raw) centre += v / 4.0;
  still_.Add(centre, t);
  std::lock_guard<std::mutex> l(mu_);
  if (!recording_) return;
  if (!still_.still()) moved_ = true;
  for (int n = 0; n < calib::kSensors; ++n) {
    sum_[n] += raw[n];
    sq_[n] += raw[n].cwiseProduct(raw[n]);
  }
  ++frames_;
  if (!head) return;
  for (int n = 0; n < calib::kSensors; ++n) temp_sum_[n] += (*head)[n];
  ++temp_n_;
}

void PostureWindow::FeedTmi(double field, double) {
  std::lock_guard<std::mutex> l(mu_);
  if (!recording_) return;
  tmi_sum_ += field;
  ++tmi_n_;
}

void PostureWindow::Begin() {
  std::lock_guard<std::mutex> l(mu_);
  recording_ = true;
  moved_ = false;
  for (int n = 0; n < calib::kSensors; ++n) sum_[n].setZero(), sq_[n].setZero();
  frames_ = tmi_n_ = temp_n_ = 0;
  tmi_sum_ = 0;
  temp_sum_.fill(0);
}

PostureWindow::Window PostureWindow::End() {
  std::lock_guard<std::mutex> l(mu_);
  recording_ = false;
  Window w;
  w.frames = frames_;
  w.tmi_readings = tmi_n_;
  w.tmi = tmi_n_ ? tmi_sum_ / tmi_n_ : 0;
  for (int n = 0; n < calib::kSensors; ++n) {
    w.mean[n] = frames_ ? Vec3(sum_[n] / frames_) : Vec3::Zero();
    w.sd[n] = frames_ ? Vec3((sq_[n] / frames_ - w.mean[n].cwiseProduct(w.mean[n]))
                                 .cwiseMax(0)
                                 .cwiseSqrt())
                      : Vec3::Zero();
  }
  w.still = !moved_ && still_.still();
  if (frames_ > 0 && temp_n_ == frames_) {
    w.head_temp_C.emplace();
    for (int n = 0; n < calib::kSensors; ++n)
      (*w.head_temp_C)[n] = temp_sum_[n] / temp_n_;
  }
  return w;
}

SessionRunner::SessionRunner(Config cfg, PostureWindow* window,
                             std::unique_ptr<drivers::platform::Platform> platform,
                             std::string capture_path, Hooks hooks)
    : cfg_(std::move(cfg)),
      window_(window),
      platform_(std::move(platform)),
      capture_path_(std::move(capture_path)),
      hooks_(std::move(hooks)) {}

SessionRunner::~SessionRunner() { Stop(); }

bool SessionRunner::Pending(const Config& cfg) {
  if (cfg.session.empty()) return false;
  const fs::path f = fs::path(cfg.state_dir) / "sessions" / cfg.session / "session.json";
  Result<std::string> text = formats::ReadFile(f.string());
  if (!text) return true;
  const nlohmann::json j = nlohmann::json::parse(*text, nullptr, false);
  return !j.is_object() || j.value("state", "") == "running";
}

void SessionRunner::Start() {
  if (thread_.joinable()) return;
  stop_ = false;
  active_ = true;
  thread_ = std::thread([this] {
    Run();
    active_ = false;
  });
}

void SessionRunner::Stop() {
  stop_ = true;
  if (thread_.joinable()) thread_.join();
}

std::string SessionRunner::state() const {
  std::lock_guard<std::mutex> l(mu_);
  return state_;
}

void SessionRunner::Log(const std::string& line) {
  spdlog::info("session {}: {}", cfg_.session, line);
  const fs::path f = fs::path(cfg_.state_dir) / "sessions" / cfg_.session / "log.txt";
  if (Status s = AppendLine(f.string(), formats::NowIso8601() + " " + line);
      !s && log_error_.empty())
    log_error_ = s.error();
}

Status SessionRunner::Logged() const {
  return log_error_.empty() ? Status::Ok() : Status(Error(log_error_));
}

struct SessionRunner::Progress {
  fs::path dir;
  std::chrono::steady_clock::time_point t0 = std::chrono::steady_clock::now();
  calib::PostureSet postures;
  std::vector<calib::Mat3> plan;
  size_t first = 0;            // the posture this run starts at
  bool platform_lost = false;  // unreachable for longer than sampler.outage_s
  // [calibration] combine: the named sessions' postures, their ids already
  // those of sets 2, 3, … (Inputs), and their files' bytes in that order.
  calib::PostureSet combined;
  std::string combined_bytes;
  nlohmann::ordered_json js;
};

// Begin, the postures of the plan one by one, then Finish; every step that
// cannot go on ends in Fail, and a stop leaves the session resumable.
void SessionRunner::Run() {
  Progress p;
  Status begun = Begin(&p);
  if (begun) begun = Logged();
  if (!begun) return Fail(&p, begun.error());
  for (size_t k = p.first; k < p.plan.size() && !stop_; ++k) {
    if (Status s = Step(k, &p); !s) return Fail(&p, s.error());
  }
  if (stop_) return Interrupted(&p);
  Park();
  if (Status s = Finish(&p); !s) Fail(&p, s.error());
}

// After the last posture the platform goes back to rest (0, 0, 0), where the rig
// is driven: its axes are then the rig's (level, x along the track), as the
// survey's attitude and the targets' fits take them. A platform that cannot
// get there is logged; the postures are in and the calibration goes on.
void SessionRunner::Park() {
  Status s = platform_->MoveTo(Vec3::Zero());
  if (s) {
    Result<drivers::platform::PlatformState> st =
        platform_->WaitInPosition(static_cast<int>(cfg_.move_timeout_s * 1000));
    if (!st) s = Error(st.error());
  }
  if (!s) Log("the platform did not return to rest (0, 0, 0): " + s.error());
}

// Posture k sampled (kept or dropped with why) and the session's files updated;
// nothing recorded when stopped meanwhile. An error ends the session.
Status SessionRunner::Step(size_t k, Progress* pp) {
  Progress& p = *pp;
  Result<calib::Posture> got = Sample(k, &p);
  if (stop_) return Status::Ok();
  if (got) {
    p.postures.push_back(*got);
  } else {
    p.js["dropped"].push_back({{"posture", k + 1}, {"reason", got.error()}});
    Log("posture " + std::to_string(k + 1) + " dropped: " + got.error());
  }
  if (p.platform_lost) {
    if (Status s = SavePostures(p); !s) return s;
    return Error("the platform was unreachable for more than " +
                 std::to_string(static_cast<int>(cfg_.outage_s)) + " s: " + got.error());
  }
  Status s = SavePostures(p);
  if (s) s = Save(&p, "running");
  if (s) s = Logged();
  if (!s) return s;
  Publish(p, "posture", k + 1);
  return Status::Ok();
}

// Stopped midway: session.json stays "running", so the next start resumes.
void SessionRunner::Interrupted(Progress* p) {
  if (Status s = Save(p, "running"); !s)
    spdlog::error("session {}: {}", cfg_.session, s.error());
  Log("interrupted after " + std::to_string(p->postures.size()) +
      " postures; it resumes on the next start");
}

// The earlier sessions [calibration] combine names, read before the platform
// turns: one that is missing or unreadable, or whose ids cannot be renumbered
// (≥ 1000000), ends the session at once.
Status SessionRunner::ReadCombined(Progress* p) {
  for (size_t f = 0; f < cfg_.combine.size(); ++f) {
    Result<CombinedSession> c = ReadCombinedSession(cfg_.state_dir, cfg_.combine[f]);
    if (!c) return Error("calibration.combine: " + c.error());
    if (Status s =
            formats::JoinPostures(std::move(c->postures), f + 1,
                                  "session '" + cfg_.combine[f] + "'", &p->combined);
        !s)
      return Error("calibration.combine: " + s.error());
    p->combined_bytes += c->text;
  }
  if (!cfg_.combine.empty()) p->js["combine"] = cfg_.combine;
  return Status::Ok();
}

// The folder, the postures of an interrupted run (kept: it resumes), the plan.
Status SessionRunner::Begin(Progress* pp) {
  Progress& p = *pp;
  p.dir = fs::path(cfg_.state_dir) / "sessions" / cfg_.session;
  std::error_code ec;
  fs::create_directories(p.dir, ec);
  if (ec)
    return Error(p.dir.string() + ": cannot create the session folder: " + ec.message());
  const std::string csv = (p.dir / "postures.csv").string();
  if (fs::is_regular_file(csv)) {  // what an interrupted run kept
    auto f = formats::ReadPostureCsv(csv);
    if (!f) return Error("cannot resume: " + f.error());
    p.postures = f->postures;
  }
  p.js["name"] = cfg_.session;
  p.js["plan"] = cfg_.plan;
  p.js["started"] = formats::NowIso8601();
  p.js["capture"] = capture_path_;
  p.js["dropped"] = nlohmann::json::array();
  if (auto old = formats::ReadFile((p.dir / "session.json").string())) {
    const nlohmann::json o = nlohmann::json::parse(*old, nullptr, false);
    if (o.is_object()) {
      p.js["started"] = o.value("started", p.js["started"].get<std::string>());
      if (o.contains("dropped")) p.js["dropped"] = o["dropped"];
    }
  }
  p.plan = sim::PlanAttitudes(PlanSteps(cfg_.plan), Seed(cfg_.session));
  p.first = p.postures.size() + p.js["dropped"].size();
  if (Status s = ReadCombined(&p); !s) return s;
  Log(p.first > 0 ? "resuming at posture " + std::to_string(p.first + 1) + " of " +
                        std::to_string(p.plan.size())
                  : "started: plan " + cfg_.plan + ", " + std::to_string(p.plan.size()) +
                        " postures");
  return Save(&p, "running");
}

Result<calib::Posture> SessionRunner::Sample(size_t k, Progress* p) {
  const Vec3 att = calib::AttitudeAngles(p->plan[k]) / calib::kDeg;
  std::string why;
  for (int attempt = 0; attempt <= cfg_.max_retries && !stop_; ++attempt) {
    if (attempt > 0) Log("posture " + std::to_string(k + 1) + ": " + why + "; again");
    Result<drivers::platform::PlatformState> st = Move(att, p);
    if (!st) {
      why = st.error();
      if (p->platform_lost) break;
      continue;
    }
    const auto end = std::chrono::steady_clock::now() +
                     std::chrono::duration<double>(cfg_.move_timeout_s);
    while (!window_->stillness().still() && std::chrono::steady_clock::now() < end &&
           !stop_)
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    if (!window_->stillness().still()) {
      why = "the field was not still (spread " +
            std::to_string(window_->stillness().spread()) + " nT)";
      continue;
    }
    window_->Begin();
    std::this_thread::sleep_for(std::chrono::duration<double>(cfg_.window_s));
    const PostureWindow::Window w = window_->End();
    const int expected = static_cast<int>(cfg_.window_s * cfg_.output_rate_hz);
    if (!w.still) {
      why = "motion during the window";
    } else if (w.frames < std::max(2, expected * 3 / 4)) {
      why = "too few samples (" + std::to_string(w.frames) + " of " +
            std::to_string(expected) + ")";
    } else if (w.tmi_readings == 0) {
      why = "no magnetometer reading in the window";
    } else {
      calib::Posture q;
      q.id = static_cast<int>(k + 1);
      q.time_s =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - p->t0).count();
      q.tmi = w.tmi;
      q.raw = w.mean;
      q.attitude = st->attitude_deg * calib::kDeg;
      if (w.head_temp_C) {  // the calibration fits the temperature model from these
        q.head_temp_c = w.head_temp_C;
        q.temp_c = calib::MeanHeadTemp(*w.head_temp_C);
      }
      return q;
    }
  }
  return Error(why);
}

// To the attitude and in position. A platform that does not answer (or
// fails) is tried again every second for up to sampler.outage_s, so an outage
// of the platform's network or power delays the session instead of ending it.
Result<drivers::platform::PlatformState> SessionRunner::Move(const Vec3& att,
                                                             Progress* p) {
  const auto first = std::chrono::steady_clock::now();
  const auto give_up = first + std::chrono::duration<double>(cfg_.outage_s);
  for (bool told = false;;) {
    Status s = platform_->MoveTo(att);
    Result<drivers::platform::PlatformState> st =
        s ? platform_->WaitInPosition(static_cast<int>(cfg_.move_timeout_s * 1000))
          : Result<drivers::platform::PlatformState>(Error(s.error()));
    const double out_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - first).count();
    if (st) {
      if (told)
        Log("the platform answers again, after " +
            std::to_string(static_cast<int>(out_s)) + " s");
      return st;
    }
    if (stop_ || std::chrono::steady_clock::now() >= give_up) {
      p->platform_lost = told;
      return st;
    }
    if (!told) {
      Log("the platform fails (" + st.error() + "); trying again for up to " +
          std::to_string(static_cast<int>(cfg_.outage_s)) + " s");
      told = true;
    }
    std::this_thread::sleep_for(std::chrono::seconds(1));
  }
}

Status SessionRunner::SavePostures(const Progress& p) {
  return formats::WriteFileAtomic(
      (p.dir / "postures.csv").string(),
      formats::FormatPostureCsv(p.postures, "session " + cfg_.session));
}

Status SessionRunner::Save(Progress* pp, const std::string& state, bool show) {
  Progress& p = *pp;
  p.js["state"] = state;
  p.js["postures_planned"] = p.plan.size();
  p.js["postures_kept"] = p.postures.size();
  p.js["elapsed_s"] =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - p.t0).count();
  if (show) {  // Fail() shows its reason instead
    std::lock_guard<std::mutex> l(mu_);
    state_ = state + " " + std::to_string(p.postures.size()) + "/" +
             std::to_string(p.plan.size());
  }
  return formats::WriteFileAtomic((p.dir / "session.json").string(), p.js.dump(2) + "\n");
}

void SessionRunner::Publish(const Progress& p, const std::string& state, size_t k,
                            const std::string& reason) {
  if (!hooks_.publish) return;
  hooks_.publish(rig::SessionLine(cfg_.session, state, k, p.plan.size(), reason));
}

// The end of every session that cannot go on: said everywhere it can be.
void SessionRunner::Fail(Progress* p, const std::string& reason) {
  p->js["reason"] = reason;
  p->js["finished"] = formats::NowIso8601();
  Status saved = Save(p, "failed", false);
  if (!saved) spdlog::error("session {}: {}", cfg_.session, saved.error());
  {
    std::lock_guard<std::mutex> l(mu_);
    state_ = "failed: " + reason;
  }
  spdlog::error("session {} failed: {}", cfg_.session, reason);
  Log("failed: " + reason);
  Publish(*p, "failed", p->postures.size(), reason);
  // session.json must say so, or the next start would resume a session that
  // the disk ended: try again each second until it can be written or we stop.
  while (!saved && !stop_) {
    std::this_thread::sleep_for(std::chrono::seconds(1));
    saved = Save(p, "failed", false);
  }
}

// The postures the calibration fits: the session's own, or with [calibration]
// combine its own (ids 1000000 + id) and the named sessions' (2000000 + id, …),
// as `tensorcal calibrate` joins several --postures files; and the digest of
// their files' bytes, in that order.
Result<SessionRunner::Fitted> SessionRunner::Inputs(const Progress& p) {
  Result<std::string> text = formats::ReadFile((p.dir / "postures.csv").string());
  if (!text) return Error(text.error());
  Fitted in;
  if (cfg_.combine.empty()) {
    in.postures = p.postures;
    in.digest = formats::Digest(*text);
    SetTemperaturesAside(&in);
    return in;
  }
  if (Status s = formats::JoinPostures(p.postures, 0, cfg_.session, &in.postures); !s)
    return Error(s.error());
  in.postures.insert(in.postures.end(), p.combined.begin(), p.combined.end());
  in.digest = formats::Digest(*text + p.combined_bytes);
  Log("calibrating " + std::to_string(in.postures.size()) +
      " postures: " + std::to_string(p.postures.size()) + " of this session, " +
      std::to_string(p.combined.size()) + " of " + std::to_string(cfg_.combine.size()) +
      " earlier");
  SetTemperaturesAside(&in);
  return in;
}

// Some postures with temperatures and some without (a session resumed after
// [temperature] was switched on or off, or combined with one recorded without
// them): the temperature model needs them all, so the calibration is made
// without one rather than failing as `tensorcal calibrate` does; session.json
// and the log say why.
void SessionRunner::SetTemperaturesAside(Fitted* in) {
  const auto has = [](const calib::Posture& q) {
    return calib::HeadTemp(q, 0).has_value();
  };
  const size_t with = std::count_if(in->postures.begin(), in->postures.end(), has);
  if (with == 0 || with == in->postures.size()) return;
  const calib::Posture& first =
      *std::find_if_not(in->postures.begin(), in->postures.end(), has);
  in->no_temperature =
      std::to_string(in->postures.size() - with) + " of " +
      std::to_string(in->postures.size()) +
      " postures have no temperature (the first: posture " + std::to_string(first.id) +
      "), so this calibration has no temperature model and postures.csv, "
      "one set of columns for all, keeps none (the capture keeps the "
      "temperature channels); start a new session with [temperature] on "
      "to fit one";
  for (calib::Posture& q : in->postures) {
    q.temp_c.reset();
    q.head_temp_c.reset();
  }
  Log("temperatures set aside: " + in->no_temperature);
}

// What the session.json says of the temperature model: fitted, or why not.
void SessionRunner::NoteTemperature(const calib::Calibration& cal, Progress* p) {
  if (!cal.temperature) return;  // no temperatures: the model without them
  const calib::TemperatureModel& t = *cal.temperature;
  const bool fitted = t.source == calib::TemperatureModel::Source::kFitted;
  p->js["temperature"] = {{"model", formats::TemperatureSourceName(t.source)},
                          {"t0_C", t.t0_C},
                          {"min_C", t.min_C},
                          {"max_C", t.max_C}};
  if (!fitted) p->js["temperature"]["why"] = t.why;
  char range[96];
  std::snprintf(range, sizeof range, "%.1f..%.1f °C, T0 %.1f °C", t.min_C, t.max_C,
                t.t0_C);
  Log(fitted ? std::string("temperature model fitted over ") + range
             : "temperature model not fitted (" + std::string(range) + "): " + t.why);
}

// Calibrates, writes the calibration and its report, and activates it if it passes.
Status SessionRunner::Finish(Progress* pp) {
  Progress& p = *pp;
  Result<Fitted> in = Inputs(p);
  if (!in) return Error(in.error());
  Result<calib::Calibration> cal = calib::Calibrate(in->postures, cfg_.calibration);
  if (!cal) {
    p.js["verdict"] = "fail";
    p.js["reasons"] = {cal.error()};
    return Error("calibration impossible: " + cal.error());
  }
  formats::CalibrationFile file{*cal, formats::NowIso8601(), in->digest};
  if (Status s = formats::WriteFileAtomic((p.dir / "calibration.json").string(),
                                          formats::FormatCalibrationJson(file));
      !s)
    return s;
  p.js["verdict"] = cal->quality.pass ? "pass" : "fail";
  p.js["reasons"] = cal->quality.reasons;
  p.js["outliers"] = cal->outliers;
  p.js["tmi_rmse_nT"] = cal->fit.tmi_rmse_nT;
  NoteTemperature(*cal, &p);
  if (!in->no_temperature.empty())
    p.js["temperature"] = {{"model", "none"}, {"why", in->no_temperature}};
  if (Status s = WriteReport(file, in->postures, p); !s) return s;
  if (cal->quality.pass) {
    if (Status s = Activate(file, &p); !s) return s;
  } else {
    Log("calibration failed its gates; the active one stays: " +
        (cal->quality.reasons.empty() ? std::string() : cal->quality.reasons.front()));
  }
  if (Status s = Logged(); !s) return s;
  p.js["finished"] = formats::NowIso8601();
  const std::string state = cal->quality.pass ? "done" : "failed";
  if (Status s = Save(&p, state); !s) return s;
  Publish(p, state, p.postures.size());
  return Status::Ok();
}

// report.html; a report gnuplot cannot draw is logged, and the calibration
// stands without it.
Status SessionRunner::WriteReport(const formats::CalibrationFile& file,
                                  const calib::PostureSet& postures, const Progress& p) {
  std::string name = (p.dir / "postures.csv").string();
  for (const std::string& id : cfg_.combine) name += " + session " + id;
  report::ReportInputs ri{file, postures, name, file.input_digest, std::nullopt, ""};
  Result<std::string> html = report::RenderReport(ri, report::ReportOptions());
  if (!html) {
    Log("no report: " + html.error());
    return Status::Ok();
  }
  return formats::WriteFileAtomic((p.dir / "report.html").string(), *html);
}

Status SessionRunner::Activate(const formats::CalibrationFile& file, Progress* p) {
  const fs::path cals = fs::path(cfg_.state_dir) / "calibrations";
  std::error_code ec;
  fs::create_directories(cals, ec);
  if (ec) return Error(cals.string() + ": cannot create: " + ec.message());
  const fs::path active = cals / "active.json";
  if (fs::exists(active)) {
    fs::copy_file(active, cals / ("previous-" + file.created + ".json"),
                  fs::copy_options::overwrite_existing, ec);
    if (ec)
      return Error(active.string() + ": cannot keep the previous one: " + ec.message());
  }
  if (Status s =
          formats::WriteFileAtomic(active.string(), formats::FormatCalibrationJson(file));
      !s)
    return Error("activation failed: " + s.error());
  p->js["activated"] = active.string();
  Log("calibration " + file.created + " passed and is now active");
  if (hooks_.activated) hooks_.activated();
  return Status::Ok();
}

}  // namespace tensorcal::daemon
