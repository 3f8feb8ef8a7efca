// Calibration sessions: plan, sample, calibrate, activate.
#include "daemon/session.h"

#include <spdlog/spdlog.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "calib/calibrate.h"
#include "formats/atomic_file.h"
#include "formats/calibration_json.h"
#include "formats/posture_csv.h"
#include "report/report.h"
#include "sim/scenario.h"

namespace tensorcal::daemon {
namespace {

namespace fs = std::filesystem;
using calib::Vec3;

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

void PostureWindow::Feed(const calib::PostureVectors& raw, double t) {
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
  frames_ = tmi_n_ = 0;
  tmi_sum_ = 0;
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
  thread_ = std::thread([this] { Run(); });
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
  std::ofstream(fs::path(cfg_.state_dir) / "sessions" / cfg_.session / "log.txt",
                std::ios::app)
      << formats::NowIso8601() << " " << line << "\n";
}

void SessionRunner::Run() {
  const fs::path dir = fs::path(cfg_.state_dir) / "sessions" / cfg_.session;
  std::error_code ec;
  fs::create_directories(dir, ec);
  const auto t0 = std::chrono::steady_clock::now();
  // Resume: the postures of an interrupted run are kept.
  calib::PostureSet postures;
  if (auto f = formats::ReadPostureCsv((dir / "postures.csv").string()))
    postures = f->postures;
  nlohmann::ordered_json js;
  js["name"] = cfg_.session;
  js["plan"] = cfg_.plan;
  js["started"] = formats::NowIso8601();
  js["capture"] = capture_path_;
  js["dropped"] = nlohmann::json::array();
  if (auto old = formats::ReadFile((dir / "session.json").string())) {
    const nlohmann::json o = nlohmann::json::parse(*old, nullptr, false);
    if (o.is_object()) {
      js["started"] = o.value("started", js["started"].get<std::string>());
      if (o.contains("dropped")) js["dropped"] = o["dropped"];
    }
  }
  const std::vector<calib::Mat3> plan =
      sim::PlanAttitudes(PlanSteps(cfg_.plan), Seed(cfg_.session));
  const size_t first = postures.size() + js["dropped"].size();
  if (first > 0)
    Log("resuming at posture " + std::to_string(first + 1) + " of " +
        std::to_string(plan.size()));
  auto save = [&](const std::string& state) {
    js["state"] = state;
    js["postures_planned"] = plan.size();
    js["postures_kept"] = postures.size();
    js["elapsed_s"] =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    (void)formats::WriteFileAtomic((dir / "session.json").string(), js.dump(2) + "\n");
    std::lock_guard<std::mutex> l(mu_);
    state_ =
        state + " " + std::to_string(postures.size()) + "/" + std::to_string(plan.size());
  };
  auto publish = [&](const std::string& state, size_t k) {
    if (!hooks_.publish) return;
    nlohmann::ordered_json j;
    j["class"] = "SESSION";
    j["name"] = cfg_.session;
    j["state"] = state;
    j["posture"] = k;
    j["of"] = plan.size();
    hooks_.publish(j.dump());
  };
  save("running");
  for (size_t k = first; k < plan.size() && !stop_; ++k) {
    const Vec3 att = calib::AttitudeAngles(plan[k]) / calib::kDeg;
    bool kept = false;
    std::string why;
    for (int attempt = 0; attempt <= cfg_.max_retries && !kept && !stop_; ++attempt) {
      if (Status s = platform_->MoveTo(att); !s) {
        why = s.error();
        continue;
      }
      Result<drivers::platform::PlatformState> st =
          platform_->WaitInPosition(static_cast<int>(cfg_.move_timeout_s * 1000));
      if (!st) {
        why = st.error();
        continue;
      }
      const auto end = std::chrono::steady_clock::now() +
                       std::chrono::duration<double>(cfg_.move_timeout_s);
      while (!window_->stillness().still() && std::chrono::steady_clock::now() < end &&
             !stop_) {
        std::this_thread::sleep_for(std::chrono::milliseconds(10));
      }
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
        calib::Posture p;
        p.id = static_cast<int>(k + 1);
        p.time_s =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        p.tmi = w.tmi;
        p.raw = w.mean;
        p.attitude = st->attitude_deg * calib::kDeg;
        postures.push_back(p);
        kept = true;
      }
      if (!kept)
        Log("posture " + std::to_string(k + 1) + ": " + why +
            (attempt < cfg_.max_retries ? "; again" : ""));
    }
    if (stop_) break;
    if (!kept) {
      js["dropped"].push_back({{"posture", k + 1}, {"reason", why}});
      Log("posture " + std::to_string(k + 1) + " dropped: " + why);
    }
    (void)formats::WriteFileAtomic(
        (dir / "postures.csv").string(),
        formats::FormatPostureCsv(postures, "session " + cfg_.session));
    save("running");
    publish("posture", k + 1);
  }
  if (stop_) {
    save("running");
    Log("interrupted after " + std::to_string(postures.size()) +
        " postures; it resumes on the next start");
    return;
  }
  Result<calib::Calibration> cal = calib::Calibrate(postures, cfg_.calibration);
  if (!cal) {
    js["verdict"] = "fail";
    js["reasons"] = {cal.error()};
    save("failed");
    Log("calibration impossible: " + cal.error());
    publish("failed", postures.size());
    return;
  }
  const std::string text = *formats::ReadFile((dir / "postures.csv").string());
  formats::CalibrationFile file{*cal, formats::NowIso8601(), formats::Digest(text)};
  (void)formats::WriteFileAtomic((dir / "calibration.json").string(),
                                 formats::FormatCalibrationJson(file));
  js["verdict"] = cal->quality.pass ? "pass" : "fail";
  js["reasons"] = cal->quality.reasons;
  js["outliers"] = cal->outliers;
  js["tmi_rmse_nT"] = cal->fit.tmi_rmse_nT;
  report::ReportInputs ri{
      file,         postures, (dir / "postures.csv").string(), file.input_digest,
      std::nullopt, ""};
  if (auto html = report::RenderReport(ri, report::ReportOptions())) {
    (void)formats::WriteFileAtomic((dir / "report.html").string(), *html);
  } else {
    Log("no report: " + html.error());
  }
  if (cal->quality.pass) {
    const fs::path cals = fs::path(cfg_.state_dir) / "calibrations";
    fs::create_directories(cals, ec);
    const fs::path active = cals / "active.json";
    if (fs::exists(active))
      fs::copy_file(active, cals / ("previous-" + file.created + ".json"),
                    fs::copy_options::overwrite_existing, ec);
    if (Status s = formats::WriteFileAtomic(active.string(),
                                            formats::FormatCalibrationJson(file));
        !s) {
      Log("activation failed: " + s.error());
    } else {
      js["activated"] = active.string();
      Log("calibration " + file.created + " passed and is now active");
      if (hooks_.activated) hooks_.activated();
    }
  } else {
    Log("calibration failed its gates; the active one stays: " +
        (cal->quality.reasons.empty() ? std::string() : cal->quality.reasons.front()));
  }
  js["finished"] = formats::NowIso8601();
  save(cal->quality.pass ? "done" : "failed");
  publish(cal->quality.pass ? "done" : "failed", postures.size());
}

}  // namespace tensorcal::daemon
