// Replaying a capture.
#include "capture/replay.h"

#include <chrono>
#include <nlohmann/json.hpp>
#include <thread>

#include "formats/stream_json.h"
#include "rig/lines.h"
#include "rig/position_track.h"
#include "rig/processor.h"

namespace tensorcal::capture {
namespace {

namespace adc = drivers::adc;
namespace tmi = drivers::tmi;
namespace platform = drivers::platform;
namespace gnss = drivers::gnss;

// Releases records as their time comes (real time) or all at once.
class Pacer {
 public:
  explicit Pacer(bool real_time) : real_time_(real_time) {}
  bool Due(const Record& r, int64_t first_mono) {
    if (!real_time_) return true;
    if (!started_) {
      start_ = std::chrono::steady_clock::now();
      started_ = true;
    }
    return std::chrono::steady_clock::now() - start_ >=
           std::chrono::nanoseconds(r.at.mono_ns - first_mono);
  }

 private:
  bool real_time_, started_ = false;
  std::chrono::steady_clock::time_point start_;
};

int64_t FirstMono(const Recording& r) {
  int64_t m = INT64_MAX;
  for (const auto* v : {&r.adc, &r.tmi, &r.platform, &r.events, &r.commands, &r.gnss}) {
    if (!v->empty()) m = std::min(m, v->front().at.mono_ns);
  }
  return m == INT64_MAX ? 0 : m;
}

class ReplayAdc final : public adc::AdcDevice {
 public:
  ReplayAdc(std::shared_ptr<Recording> r, bool rt)
      : r_(std::move(r)), pace_(rt), first_(FirstMono(*r_)) {}
  Status Start() override { return Status::Ok(); }
  Status Stop() override { return Status::Ok(); }
  Status Poll(int timeout_ms, std::vector<adc::AdcBlock>* blocks,
              std::vector<adc::AdcEvent>*) override {
    if (next_ >= r_->adc.size()) {
      std::this_thread::sleep_for(std::chrono::milliseconds(timeout_ms));
      return Status::Ok();
    }
    bool any = false;
    while (next_ < r_->adc.size() && pace_.Due(r_->adc[next_], first_)) {
      const adc::AdcBlock& b = r_->adc[next_++].adc;
      counters_.frames += b.frames();
      blocks->push_back(b);
      any = true;
    }
    if (!any)
      std::this_thread::sleep_for(std::chrono::milliseconds(std::min(timeout_ms, 5)));
    return Status::Ok();
  }
  const adc::AdcCounters& counters() const override { return counters_; }
  std::string name() const override { return "adc replay"; }

 private:
  std::shared_ptr<Recording> r_;
  Pacer pace_;
  int64_t first_;
  size_t next_ = 0;
  adc::AdcCounters counters_;
};

class ReplayTmi final : public tmi::TmiSource {
 public:
  ReplayTmi(std::shared_ptr<Recording> r, bool rt, std::unique_ptr<tmi::LineParser> p)
      : r_(std::move(r)), pace_(rt), first_(FirstMono(*r_)), parser_(std::move(p)) {}
  Status Poll(int timeout_ms, std::vector<tmi::TmiReading>* out) override {
    bool any = false;
    while (next_ < r_->tmi.size() && pace_.Due(r_->tmi[next_], first_)) {
      Play(r_->tmi[next_++], out);
      any = true;
    }
    if (!any)
      std::this_thread::sleep_for(std::chrono::milliseconds(std::min(timeout_ms, 5)));
    return Status::Ok();
  }
  const tmi::TmiCounters& counters() const override { return counters_; }
  std::string name() const override { return "tmi replay"; }
  void TakeRejected(std::vector<tmi::TmiRejected>* out) override {
    rejected_.MoveTo(out);
  }

 private:
  std::shared_ptr<Recording> r_;
  Pacer pace_;
  int64_t first_;
  // A line through the parser, a reading as it was, a rejection as it was.
  void Play(const Record& rec, std::vector<tmi::TmiReading>* out) {
    if (rec.type == RecordType::kTmiReading) {
      ++counters_.readings;
      out->push_back(
          {rec.tmi.field_nT, rec.tmi.quality, rec.tmi.device_time, rec.at, ""});
      return;
    }
    if (rec.type == RecordType::kTmiRejected) {
      ++counters_.garbage;
      rejected_.Add({rec.at, rec.text, rec.why});
      return;
    }
    ++counters_.lines;
    const tmi::TmiParse p = parser_->Parse(rec.text);
    if (p.outcome == tmi::ParseOutcome::kReading) {
      ++counters_.readings;
      out->push_back(
          {p.line.field_nT, p.line.quality, p.line.device_time, rec.at, rec.text});
      return;
    }
    ++(p.outcome == tmi::ParseOutcome::kLowQuality ? counters_.low_quality
                                                   : counters_.garbage);
    rejected_.Add({rec.at, rec.text, p.why});
  }
  tmi::RejectedHold rejected_;
  std::unique_ptr<tmi::LineParser> parser_;
  size_t next_ = 0;
  tmi::TmiCounters counters_;
};

// Plays the recorded readings back in order; commands are accepted and ignored
// (the recording already holds where the platform went).
class ReplayPlatform final : public platform::Platform {
 public:
  explicit ReplayPlatform(std::shared_ptr<Recording> r) : r_(std::move(r)) {}
  Status MoveTo(const platform::Vec3&) override { return Status::Ok(); }
  Status Stop() override { return Status::Ok(); }
  Status Home() override { return Status::Ok(); }
  Result<platform::PlatformState> Read() override {
    if (r_->platform.empty())
      return Error("platform replay: the capture holds no platform readings");
    const PlatformReading& p =
        r_->platform[std::min(next_, r_->platform.size() - 1)].platform;
    if (next_ < r_->platform.size()) ++next_;
    platform::PlatformState s;
    s.attitude_deg = {p.roll_deg, p.pitch_deg, p.yaw_deg};
    s.moving = p.status & 1;
    s.in_position = p.status & 2;
    s.fault = p.status & 4;
    s.homed = p.status & 8;
    s.fault_code = p.fault_code;
    return s;
  }
  Result<platform::PlatformState> WaitInPosition(int) override {
    for (;;) {
      Result<platform::PlatformState> s = Read();
      if (!s || s->in_position || next_ >= r_->platform.size()) return s;
    }
  }
  std::string name() const override { return "platform replay"; }

 private:
  std::shared_ptr<Recording> r_;
  size_t next_ = 0;
};

// The recorded reports, paced like the other devices.
class ReplayGnss final : public gnss::GnssSource {
 public:
  ReplayGnss(std::shared_ptr<Recording> r, bool rt)
      : r_(std::move(r)), pace_(rt), first_(FirstMono(*r_)) {}
  Status Poll(int timeout_ms, std::vector<gnss::Tpv>* out) override {
    bool any = false;
    while (next_ < r_->gnss.size() && pace_.Due(r_->gnss[next_], first_)) {
      const gnss::Tpv& t = r_->gnss[next_++].gnss;
      ++counters_.reports;
      if (t.mode < 2) ++counters_.no_fix;
      fixed_ = t.mode >= 2;
      out->push_back(t);
      any = true;
    }
    if (!any)
      std::this_thread::sleep_for(std::chrono::milliseconds(std::min(timeout_ms, 5)));
    return Status::Ok();
  }
  gnss::GnssState state() const override {
    return fixed_ ? gnss::GnssState::kOk : gnss::GnssState::kNoFix;
  }
  const gnss::GnssCounters& counters() const override { return counters_; }
  std::string name() const override { return "gnss replay"; }

 private:
  std::shared_ptr<Recording> r_;
  Pacer pace_;
  int64_t first_;
  size_t next_ = 0;
  bool fixed_ = false;
  gnss::GnssCounters counters_;
};

// A block whose first frame is past where the previous one ended, with no gap
// of its own: the blocks between were in records the reader skipped as
// corrupt. One whose count went back starts another run of the card (a later
// capture file of a restarted daemon, or files given out of order). Every lost
// frame is a gap, so both are marked too.
void MarkHole(adc::AdcBlock* b, std::optional<uint64_t>* next_frame) {
  if (*next_frame && b->first_frame != **next_frame && !b->gap_before) {
    b->gap_before = true;
    b->gap_reason =
        b->first_frame > **next_frame
            ? std::to_string(b->first_frame - **next_frame) +
                  " frames missing from the capture (corrupt records skipped)"
            : "the frame count went back from " + std::to_string(**next_frame) + " to " +
                  std::to_string(b->first_frame) + " (another run of the card)";
  }
  *next_frame = b->first_frame + b->frames();
}

}  // namespace

Result<std::shared_ptr<Recording>> Recording::Load(const std::string& path) {
  Result<std::unique_ptr<CaptureReader>> reader = CaptureReader::Open(path);
  if (!reader) return Error(reader.error());
  auto rec = std::make_shared<Recording>();
  Result<rig::RigConfig> rig = rig::RigConfig::FromJson((*reader)->header_json(), path);
  if (!rig) return Error(rig.error());
  rec->rig_ = *rig;
  while (std::optional<Record> r = (*reader)->Next()) {
    switch (r->type) {
      case RecordType::kAdcBlock:
        rec->adc.push_back(std::move(*r));
        break;
      case RecordType::kTmiLine:
      case RecordType::kTmiReading:
      case RecordType::kTmiRejected:
        rec->tmi.push_back(std::move(*r));
        break;
      case RecordType::kPlatform:
        rec->platform.push_back(std::move(*r));
        break;
      case RecordType::kEvent:
        rec->events.push_back(std::move(*r));
        break;
      case RecordType::kPlatformCommand:
        rec->commands.push_back(std::move(*r));
        break;
      case RecordType::kGnssTpv:
        rec->gnss.push_back(std::move(*r));
        break;
    }
  }
  rec->warnings_ = (*reader)->warnings();
  return rec;
}

std::unique_ptr<adc::AdcDevice> MakeReplayAdc(std::shared_ptr<Recording> r,
                                              bool real_time) {
  return std::make_unique<ReplayAdc>(std::move(r), real_time);
}

std::unique_ptr<tmi::TmiSource> MakeReplayTmi(std::shared_ptr<Recording> r,
                                              bool real_time,
                                              const tmi::ParserOptions& parser) {
  auto p = tmi::LineParser::Create(parser);
  if (!p) p = tmi::LineParser::Create(tmi::ParserOptions());
  return std::make_unique<ReplayTmi>(std::move(r), real_time, std::move(*p));
}

std::unique_ptr<platform::Platform> MakeReplayPlatform(std::shared_ptr<Recording> r) {
  return std::make_unique<ReplayPlatform>(std::move(r));
}

std::unique_ptr<gnss::GnssSource> MakeReplayGnss(std::shared_ptr<Recording> r,
                                                 bool real_time) {
  return std::make_unique<ReplayGnss>(std::move(r), real_time);
}

std::optional<GnssHeader> ReadGnssHeader(const std::string& header_json) {
  const nlohmann::json h = nlohmann::json::parse(header_json, nullptr, false);
  if (!h.is_object() || !h.contains("gnss") || !h["gnss"].is_object())
    return std::nullopt;
  const nlohmann::json& g = h["gnss"];
  GnssHeader out;
  if (g.contains("device") && g["device"].is_string()) out.device = g["device"];
  if (g.contains("stale_s") && g["stale_s"].is_number()) out.stale_s = g["stale_s"];
  if (g.contains("heading_offset_deg") && g["heading_offset_deg"].is_number())
    out.heading_offset_deg = g["heading_offset_deg"];
  return out;
}

namespace {

class FilePlayback final : public drivers::Playback {
 public:
  explicit FilePlayback(std::string path) : path_(std::move(path)) {}
  Result<std::unique_ptr<adc::AdcDevice>> ReplayAdc(bool real_time) override {
    if (Status s = Load(); !s) return Error(s.error());
    return MakeReplayAdc(recording_, real_time);
  }
  Result<std::unique_ptr<tmi::TmiSource>> ReplayTmi(
      bool real_time, const tmi::ParserOptions& parser) override {
    if (Status s = Load(); !s) return Error(s.error());
    return MakeReplayTmi(recording_, real_time, parser);
  }
  Result<std::unique_ptr<platform::Platform>> ReplayPlatform() override {
    if (Status s = Load(); !s) return Error(s.error());
    return MakeReplayPlatform(recording_);
  }
  Result<std::unique_ptr<gnss::GnssSource>> ReplayGnss(bool real_time) override {
    if (Status s = Load(); !s) return Error(s.error());
    return MakeReplayGnss(recording_, real_time);
  }

 private:
  Status Load() {
    if (recording_) return Status::Ok();
    Result<std::shared_ptr<Recording>> r = Recording::Load(path_);
    if (!r) return Error(r.error());
    recording_ = *r;
    return Status::Ok();
  }
  std::string path_;
  std::shared_ptr<Recording> recording_;  // shared by the devices it opened
};

}  // namespace

std::shared_ptr<drivers::Playback> CapturePlayback(std::string path) {
  return std::make_shared<FilePlayback>(std::move(path));
}

namespace {

// Where the lines go: each to a function, or appended to a buffer.
struct LineOut {
  const std::function<void(const std::string&)>* lines = nullptr;
  const TextSink* text = nullptr;  // set: instead of lines
};

// The replay of one capture: one NDJSON line per record, through the formatters
// the daemon uses.
class Replayer {
 public:
  Replayer(const rig::RigConfig& rig, const ReplayOptions& o,
           std::unique_ptr<tmi::LineParser> parser, const LineOut& out,
           const FrameSink& frames, const std::optional<GnssHeader>& gnss)
      : proc_(rig, o.decimate),
        parser_(std::move(parser)),
        out_(out),
        frame_sink_(frames),
        observe_(o.observe),
        observe_fix_(o.observe_fix) {
    if (o.calibration) proc_.SetCalibration(*o.calibration, o.calibration_id);
    if (gnss)
      track_.emplace(rig::PositionTrackOptions{
          .stale_s = gnss->stale_s, .heading_offset_deg = gnss->heading_offset_deg});
  }
  void Play(Record& r);
  ReplaySummary sum;

 private:
  // The daemon's stream clock: seconds since the first frame; none before it.
  std::optional<double> T(const Record& r) const {
    if (!t0_) return std::nullopt;
    return (r.at.mono_ns - *t0_) / 1e9;
  }
  void Adc(Record& r);
  void TensorLines();
  void TmiLine(const Record& r);
  void Command(const Record& r);
  void Emit(const std::string& line) {
    if (!out_.text) return (*out_.lines)(line);
    *out_.text->text += line;
    *out_.text->text += '\n';
    out_.text->written();
  }
  rig::Processor proc_;
  std::unique_ptr<tmi::LineParser> parser_;
  const LineOut& out_;
  const FrameSink& frame_sink_;  // set: TENSOR frames go there, not to out_
  const FrameSink& observe_;     // set: TENSOR frames go there too
  const std::function<void(const gnss::Tpv&)>& observe_fix_;  // and the reports
  std::optional<int64_t> t0_;  // the first frame's, as in the daemon (TENSOR t = 0)
  std::vector<rig::TensorFrame> frames_;
  std::string line_;                    // the TENSOR line being written, for out_.lines
  std::optional<uint64_t> next_frame_;  // where the next block should start
  std::optional<rig::PositionTrack> track_;  // when the capture had a receiver
};

void Replayer::Play(Record& r) {
  switch (r.type) {
    case RecordType::kAdcBlock:
      return Adc(r);
    case RecordType::kTmiLine:
      return TmiLine(r);
    case RecordType::kTmiReading:
      ++sum.tmi_readings;
      Emit(rig::TmiLine({.utc_ns = r.at.utc_ns,
                         .t = T(r),
                         .field_nT = r.tmi.field_nT,
                         .quality = r.tmi.quality}));
      return;
    case RecordType::kTmiRejected:
      ++sum.tmi_rejected;
      Emit(rig::TmiLine(
          {.utc_ns = r.at.utc_ns, .t = T(r), .reading = false, .dropped = r.why}));
      return;
    case RecordType::kPlatform:
      ++sum.platform;
      Emit(rig::PlatformLine({r.at.utc_ns, r.platform.roll_deg, r.platform.pitch_deg,
                              r.platform.yaw_deg, r.platform.status}));
      return;
    case RecordType::kPlatformCommand:
      return Command(r);
    case RecordType::kEvent:
      ++sum.events;
      Emit(rig::EventLine(r.at.utc_ns, r.text));
      return;
    case RecordType::kGnssTpv:
      ++sum.gnss;
      if (track_) track_->Add(r.gnss);
      if (observe_fix_) observe_fix_(r.gnss);
      return;
  }
}

void Replayer::Adc(Record& r) {
  ++sum.adc_blocks;
  sum.frames += r.adc.frames();
  MarkHole(&r.adc, &next_frame_);
  frames_.clear();
  proc_.Process(r.adc, &frames_);
  if (track_) rig::SetPositions(*track_, &frames_);
  for (const rig::TensorFrame& f : frames_) {
    if (!t0_) t0_ = f.mono_ns;
    if (f.gap_before) ++sum.gaps;
    ++sum.tensors;
  }
  if (!frame_sink_) TensorLines();
  if (frame_sink_ && !frames_.empty()) frame_sink_(frames_);
  if (observe_ && !frames_.empty()) observe_(frames_);
}

// The block's TENSOR lines, formatted where they go: straight into the text
// buffer (one call of `written` per block), or one reused string per line.
void Replayer::TensorLines() {
  if (frames_.empty()) return;
  if (!out_.text) {
    for (const rig::TensorFrame& f : frames_) {
      line_.clear();
      rig::AppendTensorLine(f, *t0_, &line_);
      (*out_.lines)(line_);
    }
    return;
  }
  std::string* text = out_.text->text;
  for (const rig::TensorFrame& f : frames_) {
    rig::AppendTensorLine(f, *t0_, text);
    *text += '\n';
  }
  out_.text->written();
}

void Replayer::TmiLine(const Record& r) {
  ++sum.tmi_lines;
  const tmi::TmiParse p = parser_->Parse(r.text);
  rig::TmiReport rep{.utc_ns = r.at.utc_ns, .t = T(r)};
  if (p.outcome == tmi::ParseOutcome::kReading) {
    ++sum.tmi_readings;
    rep.field_nT = p.line.field_nT;
    rep.quality = p.line.quality;
  } else {
    rep.reading = false;
    rep.dropped = p.why;
  }
  Emit(rig::TmiLine(rep));
}

void Replayer::Command(const Record& r) {
  ++sum.commands;
  rig::CommandReport c{.utc_ns = r.at.utc_ns,
                       .command = std::string(CommandName(r.command.kind)),
                       .error = r.command.error};
  if (r.command.kind == PlatformCommand::Kind::kMove)
    c.attitude_deg =
        calib::Vec3(r.command.roll_deg, r.command.pitch_deg, r.command.yaw_deg);
  Emit(rig::PlatformCommandLine(c));
}

}  // namespace

namespace {

// One capture's records into the replayer; `first` is the pacing origin, kept
// across files so that real time runs on over a rotation.
void PlayFile(CaptureReader* reader, const ReplayOptions& o,
              std::optional<int64_t>* first, std::chrono::steady_clock::time_point wall0,
              Replayer* replayer) {
  while (std::optional<Record> r = reader->Next()) {
    if (!*first) *first = r->at.mono_ns;
    if (o.real_time)
      std::this_thread::sleep_until(wall0 +
                                    std::chrono::nanoseconds(r->at.mono_ns - **first));
    replayer->Play(*r);
  }
  for (const std::string& w : reader->warnings()) replayer->sum.warnings.push_back(w);
}

}  // namespace

namespace {

Result<ReplaySummary> ReplayTo(std::span<const std::string> paths, const ReplayOptions& o,
                               const LineOut& out, const FrameSink& frame_sink) {
  if (paths.empty()) return Error("no capture to replay");
  std::optional<Replayer> replayer;
  std::string rig0;  // the first file's rig: every later file must have the same
  std::optional<int64_t> first;
  const auto wall0 = std::chrono::steady_clock::now();
  for (const std::string& path : paths) {
    Result<std::unique_ptr<CaptureReader>> reader = CaptureReader::Open(path);
    if (!reader) return Error(reader.error());
    Result<rig::RigConfig> rig = rig::RigConfig::FromJson((*reader)->header_json(), path);
    if (!rig) return Error(rig.error());
    if (!replayer) {
      Result<std::unique_ptr<tmi::LineParser>> parser = tmi::LineParser::Create(o.tmi);
      if (!parser) return Error(path + ": " + parser.error());
      replayer.emplace(*rig, o, std::move(*parser), out, frame_sink,
                       ReadGnssHeader((*reader)->header_json()));
      rig0 = rig->ToJson();
    } else if (rig->ToJson() != rig0) {
      return Error(path + ": its rig (channels, scales, baseline) is not that of " +
                   paths.front() + "; replay the two separately");
    }
    PlayFile(reader->get(), o, &first, wall0, &*replayer);
  }
  return replayer->sum;
}

}  // namespace

Result<ReplaySummary> Replay(std::span<const std::string> paths, const ReplayOptions& o,
                             const std::function<void(const std::string&)>& sink,
                             const FrameSink& frame_sink) {
  return ReplayTo(paths, o, LineOut{.lines = &sink}, frame_sink);
}

Result<ReplaySummary> Replay(std::span<const std::string> paths, const ReplayOptions& o,
                             const TextSink& text, const FrameSink& frame_sink) {
  return ReplayTo(paths, o, LineOut{.text = &text}, frame_sink);
}

Result<ReplaySummary> Replay(const std::string& path, const ReplayOptions& o,
                             const std::function<void(const std::string&)>& sink,
                             const FrameSink& frame_sink) {
  return Replay(std::span<const std::string>(&path, 1), o, sink, frame_sink);
}

}  // namespace tensorcal::capture
