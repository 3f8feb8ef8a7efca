// NetcdfSink: TENSOR frames through a queue to a rotated NetCDF file.
#include "daemon/sinks/netcdf_sink.h"

#include <pthread.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <ctime>
#include <filesystem>
#include <limits>

#include "formats/atomic_file.h"
#include "formats/calibration_json.h"

namespace tensorcal::daemon {

namespace fs = std::filesystem;

std::vector<formats::Key<NetcdfSinkOptions>> NetcdfKeys(const std::string& prefix) {
  using O = NetcdfSinkOptions;
  const O d;
  const formats::KeyRange positive{0, std::numeric_limits<double>::infinity(), true};
  return {
      formats::Boolean<O>(
          prefix + "enabled", [](auto& o) -> auto& { return o.enabled; }, d.enabled,
          "write every TENSOR frame to NetCDF-CF survey files"),
      formats::Text<O>(
          prefix + "dir", [](auto& o) -> auto& { return o.dir; }, d.dir, {},
          "folder of the files (\"\": STATE_DIR/survey)"),
      formats::Number<O>(
          prefix + "rotate_mb", [](auto& o) -> auto& { return o.rotate_mb; }, d.rotate_mb,
          positive, "a new file beyond this size"),
      formats::Number<O>(
          prefix + "flush_s", [](auto& o) -> auto& { return o.flush_s; }, d.flush_s,
          {0.05, 3600, false}, "written and synced this often: what a power cut loses"),
  };
}

namespace {

// The survey files: the rig and the config file's text in their attributes.
Result<std::unique_ptr<Sink>> OpenNetcdf(const NetcdfSinkOptions& options,
                                         const SinkContext& c) {
  NetcdfSinkOptions o = options;
  if (o.dir.empty()) o.dir = (fs::path(c.state_dir) / "survey").string();
  o.rig_json = c.rig_json;
  if (!c.config_path.empty()) {
    if (auto text = formats::ReadFile(c.config_path)) o.config = *text;
  }
  auto sink = NetcdfSink::Start(o);
  if (!sink) return Error(sink.error());
  spdlog::info("netcdf: survey files in {}", o.dir);
  return std::unique_ptr<Sink>(std::move(*sink));
}

}  // namespace

SinkRow NetcdfSinkRow() {
  return SinkRowOf<NetcdfSinkOptions>({
      .name = "netcdf",
      .section = "netcdf",
      .keys = NetcdfKeys,
      .enabled = [](const NetcdfSinkOptions& o) { return o.enabled; },
      .open = OpenNetcdf,
  });
}

bool NetcdfSinkOptions::IsValid(std::string* error) const {
  if (dir.empty()) {
    *error = "[netcdf] dir is empty (the daemon derives STATE_DIR/survey)";
    return false;
  }
  if (!(rotate_mb > 0) || !(flush_s > 0) || queue_frames == 0) {
    *error = "[netcdf] needs rotate_mb > 0, flush_s > 0 and queue_frames > 0";
    return false;
  }
  return true;
}

NetcdfSink::NetcdfSink(NetcdfSinkOptions o) : o_(std::move(o)) {}

Result<std::unique_ptr<NetcdfSink>> NetcdfSink::Start(NetcdfSinkOptions o) {
  std::string why;
  if (!o.IsValid(&why)) return Error(why);
  std::error_code ec;
  fs::create_directories(o.dir, ec);
  if (ec) return Error(o.dir + ": cannot create the survey folder: " + ec.message());
  std::unique_ptr<NetcdfSink> s(new NetcdfSink(std::move(o)));
  s->last_flush_ = std::chrono::steady_clock::now();
  s->thread_ = std::thread([p = s.get()] { p->Run(); });
  return s;
}

NetcdfSink::~NetcdfSink() {
  {
    std::lock_guard<std::mutex> l(mu_);
    stop_ = true;
  }
  wake_.notify_one();
  thread_.join();
}

void NetcdfSink::Publish(std::span<const Line> lines) {
  uint64_t lost = 0;
  {
    std::lock_guard<std::mutex> l(mu_);
    for (const Line& line : lines) {
      if (line.cls == LineClass::kTarget) target_lines_.emplace_back(line.json);
      if (line.cls != LineClass::kTensor || !line.frame) continue;
      if (queue_.size() >= o_.queue_frames) {
        ++lost;
      } else {
        queue_.push_back(*line.frame);
      }
    }
    health_.dropped += lost;
  }
  wake_.notify_one();
}

void NetcdfSink::SetCalibration(const std::string& id, const std::string& json) {
  std::lock_guard<std::mutex> l(mu_);
  calibrations_[id] = json;
}

SinkHealth NetcdfSink::Health() const {
  std::lock_guard<std::mutex> l(mu_);
  return health_;
}

double NetcdfSink::ThreadCpuSeconds() const {
  clockid_t clock{};
  timespec ts{};
  if (pthread_getcpuclockid(const_cast<std::thread&>(thread_).native_handle(), &clock) !=
          0 ||
      clock_gettime(clock, &ts) != 0)
    return 0;
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}

std::vector<std::string> NetcdfSink::files() const {
  std::lock_guard<std::mutex> l(mu_);
  return files_;
}

void NetcdfSink::Fail(const std::string& why) {
  std::lock_guard<std::mutex> l(mu_);
  if (health_.ok) spdlog::error("netcdf: {}", why);  // once per failure, not per block
  health_.ok = false;
  health_.why = why;
}

// Wakes for frames or every 100 ms; writes, flushes every flush_s; at the end
// writes what is left and closes the file.
void NetcdfSink::Run() {
  const auto every = std::chrono::duration<double>(o_.flush_s);
  for (bool stopping = false; !stopping;) {
    {
      std::unique_lock<std::mutex> l(mu_);
      wake_.wait_for(l, std::chrono::milliseconds(100),
                     [&] { return stop_ || queue_.size() >= 4096; });
      stopping = stop_;
      taken_.swap(queue_);
      targets_taken_.swap(target_lines_);
    }
    Write(taken_);
    taken_.clear();
    WriteTargets(targets_taken_);  // after their frames: the file they go beside exists
    targets_taken_.clear();
    const auto now = std::chrono::steady_clock::now();
    if (w_ && (stopping || now - last_flush_ >= every)) {
      last_flush_ = now;
      if (Status s = w_->Flush(); !s) Fail(s.error());
    }
  }
  if (w_) {
    if (Status s = w_->Close(); !s) Fail(s.error());
  }
}

void NetcdfSink::Write(const std::vector<rig::TensorFrame>& frames) {
  size_t from = 0;
  while (from < frames.size()) {
    // The run of frames with the open file's calibration; another one opens a file.
    const rig::CalibrationId cal = frames[from].calibration;
    const std::string& id = cal.str();
    size_t to = from;
    while (to < frames.size() && frames[to].calibration == cal) ++to;
    const bool full = w_ && w_->bytes() > o_.rotate_mb * 1e6;
    if (!w_ || id != w_calibration_ || full) {
      if (Status s = Open(id); !s) {
        Fail(s.error());
        std::lock_guard<std::mutex> l(mu_);
        health_.dropped += to - from;
        from = to;
        continue;
      }
    }
    const std::span<const rig::TensorFrame> run(frames.data() + from, to - from);
    if (Status s = w_->Append(run); !s) {
      Fail(s.error());
      w_.reset();  // a fresh file at the next frames
    } else {
      written_ += run.size();
    }
    from = to;
  }
}

// Each target into the list of the file open when it was first reported; every
// list that changed is written again, whole, beside its file.
void NetcdfSink::WriteTargets(const std::vector<std::string>& lines) {
  std::vector<std::string> changed;
  for (const std::string& line : lines) {
    auto r = formats::TargetFromLine(line);
    if (!r || (!w_ && !file_of_target_.count(r->target.id))) {
      Fail(r ? "a target arrived before any survey file" : r.error());
      continue;
    }
    const auto at = file_of_target_.emplace(r->target.id, w_ ? w_->path() : "").first;
    std::vector<formats::TargetRecord>& list = targets_by_file_[at->second];
    auto same = std::find_if(list.begin(), list.end(),
                             [&](const auto& t) { return t.target.id == r->target.id; });
    if (same == list.end()) {
      list.push_back(*r);
    } else {
      *same = *r;
    }
    if (std::find(changed.begin(), changed.end(), at->second) == changed.end())
      changed.push_back(at->second);
  }
  for (const std::string& nc : changed) {
    const std::string path = fs::path(nc).replace_extension(".targets.geojson").string();
    if (Status s = formats::WriteTargetsFile(path, targets_by_file_[nc],
                                             formats::TargetsFormat::kGeoJson);
        !s)
      Fail(s.error());
  }
}

Status NetcdfSink::Open(const std::string& calibration_id) {
  if (w_) {
    Status s = w_->Close();
    w_.reset();
    if (!s) return s;
  }
  rig::NetcdfOptions no;
  no.calibration_id = calibration_id;
  no.rig_json = o_.rig_json;
  no.config = o_.config;
  no.source = "tensorcald";
  const std::string stem = "survey-" + formats::NowIso8601();
  no.trajectory = stem;
  {
    std::lock_guard<std::mutex> l(mu_);
    auto c = calibrations_.find(calibration_id);
    if (c != calibrations_.end()) no.calibration_json = c->second;
  }
  const fs::path p = formats::UnusedPath((fs::path(o_.dir) / stem).string(), ".nc");
  auto w = rig::NetcdfWriter::Create(p.string(), no);
  if (!w) return Error(w.error());
  w_ = std::move(*w);
  w_calibration_ = calibration_id;
  last_flush_ = std::chrono::steady_clock::now();
  std::lock_guard<std::mutex> l(mu_);
  files_.push_back(p.string());
  health_.ok = true;
  health_.why.clear();
  spdlog::info("netcdf: writing {}", p.string());
  return Status::Ok();
}

}  // namespace tensorcal::daemon
