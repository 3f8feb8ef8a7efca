// Capture tools: record the simulated rig, replay a capture.
#include "cli/capture_tools.h"

#include <arpa/inet.h>
#include <mosquitto.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <iostream>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "capture/capture.h"
#include "capture/replay.h"
#include "cli/console_tool.h"
#include "cli/record_survey.h"
#include "daemon/sinks/mqtt_sink.h"
#include "drivers/adc/sim_adc.h"
#include "drivers/tmi/sim_tmi.h"
#include "formats/atomic_file.h"
#include "formats/calibration_json.h"
#include "formats/scenario_toml.h"
#include "formats/targets_file.h"
#include "rig/netcdf_writer.h"
#include "rig/rig_config.h"
#include "rig/target_chain.h"
#include "rig/tensor_csv.h"

namespace tensorcal::cli {
namespace {

struct RecordArgs {
  std::string out, scenario, config;
  double seconds = 1, tmi_rate = 2, platform_rate = 10;
  unsigned rate = 200;
  uint64_t seed = 7;
  int64_t gap_at = -1, gap_frames = 25;
} g_rec;
CLI::App* g_rec_cmd = nullptr;
CLI::Option* g_rec_rate = nullptr;  // given: overrides the config's [adc] rate_hz

struct StreamArgs {
  std::string connect = "127.0.0.1:4850";
  int after = -1;      // stop this many TENSOR lines after the first CALIBRATION
  double seconds = 0;  // stop after this long (0: never)
  int every = 1;       // print every n-th TENSOR line
  std::string mqtt;    // HOST:PORT of a broker: show a remote rig instead
  std::string rig;     // its rig_id
  std::string ca_file, credentials_file;  // TLS (mqtts) and "user:password"
} g_str;
CLI::App* g_str_cmd = nullptr;

struct ReplayArgs {
  std::vector<std::string> captures;  // in order: a rotated capture's files as one
  std::string calibration, out = "-", tmi_format = "gsm19", format = "ndjson";
  std::string targets;  // --targets FILE: the target chain's GeoJSON
  int decimate = 1;
  bool real_time = false;
} g_rep;
CLI::App* g_rep_cmd = nullptr;
CLI::Option* g_rep_decimate = nullptr;  // given: overrides the capture's own

// A fixed clock, so that the same command always writes the same capture.
constexpr int64_t kMono0 = 1'000'000'000'000;
constexpr int64_t kUtc0 = 1797120000LL * 1'000'000'000;  // 2026-12-13T00:00:00Z

drivers::Timestamp At(double t) {
  const auto ns = static_cast<int64_t>(std::llround(t * 1e9));
  return {kMono0 + ns, kUtc0 + ns};
}

calib::Vec3 AttitudeDeg(double t) {  // a platform turning about all three axes
  return {10 * std::sin(0.3 * t), 20 * std::sin(0.5 * t), 30 * t};
}

// --gap-at: an overrun, as the driver sees it: frames missing, the gap marked on
// the first block after them, frames counted as received.
void InjectGap(drivers::adc::AdcBlock* b, uint64_t* dropped, bool* gap_pending) {
  const uint64_t card_first = b->first_frame;
  const size_t n = b->frames();
  const uint64_t lost_before = *dropped;
  if (g_rec.gap_at >= 0 && card_first >= static_cast<uint64_t>(g_rec.gap_at) &&
      *dropped < static_cast<uint64_t>(g_rec.gap_frames)) {
    const size_t skip = std::min<size_t>(n, g_rec.gap_frames - *dropped);
    b->codes.erase(b->codes.begin(),
                   b->codes.begin() + static_cast<std::ptrdiff_t>(skip * b->channels));
    *dropped += skip;
    *gap_pending = true;
  }
  b->first_frame = card_first - lost_before;
  if (*gap_pending && !b->codes.empty()) {
    b->gap_before = true;
    b->gap_reason = "FIFO overrun";
    *gap_pending = false;
  }
}

// The blocks of the simulated card until --seconds, with the magnetometer's lines
// and the platform's readings up to each block's end, into w.
Status RecordSimBlocks(drivers::adc::AdcDevice* adc, const sim::Scenario& scenario,
                       capture::CaptureWriter* w) {
  const uint64_t total = static_cast<uint64_t>(g_rec.seconds * g_rec.rate);
  uint64_t frames = 0, next_tmi = 0, next_plat = 0, dropped = 0;
  bool gap_pending = false;
  while (frames < total) {
    std::vector<drivers::adc::AdcBlock> blocks;
    if (Status s = adc->Poll(50, &blocks, nullptr); !s) {  // 50 ms of frames
      return s;
    }
    for (drivers::adc::AdcBlock& b : blocks) {
      const uint64_t card_first = b.first_frame;
      const size_t n = b.frames();
      const double t_end = static_cast<double>(card_first + n) / g_rec.rate;
      InjectGap(&b, &dropped, &gap_pending);
      b.at = At(t_end);
      frames += n;
      for (; next_tmi / g_rec.tmi_rate <= t_end; ++next_tmi) {
        const double t = next_tmi / g_rec.tmi_rate;
        w->Add(capture::TmiLineRecord(
            At(t), drivers::tmi::SimTmi::FormatLine(drivers::tmi::LineFormat::kGsm19, t,
                                                    sim::TotalFieldAt(scenario, t), 99)
                       .substr(0, 21)));
      }
      for (; next_plat / g_rec.platform_rate <= t_end; ++next_plat) {
        const double t = next_plat / g_rec.platform_rate;
        const calib::Vec3 a = AttitudeDeg(t);
        w->Add(capture::PlatformRecord(At(t), {a.x(), a.y(), a.z(), 1, 0}));
      }
      if (!b.codes.empty()) w->Add(capture::AdcRecord(b));
    }
  }
  return Status::Ok();
}

// The capture's header: the rig, the simulated devices and the command line.
std::string RecordSimHeader(const rig::RigConfig& rig) {
  nlohmann::ordered_json header;
  header["format"] = "tensorcal-capture/1";
  header["rig"] = nlohmann::json::parse(rig.ToJson());
  header["devices"] = {{"adc", "sim"}, {"tmi", "sim (gsm19)"}, {"platform", "sim"}};
  header["made_by"] =
      "tensorcal record-sim --seconds " + std::to_string(g_rec.seconds) + " --rate " +
      std::to_string(g_rec.rate) + " --seed " + std::to_string(g_rec.seed) +
      (g_rec.gap_at >= 0 ? " --gap-at " + std::to_string(g_rec.gap_at) : "");
  return header.dump();
}

int RunRecordSim() {
  if (!g_rec.config.empty()) {  // a survey of the rig a tensorcald config describes
    RecordSurveyArgs a{g_rec.config, g_rec.out, g_rec.seconds, g_rec.seed, {}, {}};
    if (g_rec_rate->count()) a.rate = g_rec.rate;
    if (!g_rec.scenario.empty()) a.scenario = g_rec.scenario;
    return RecordSurvey(a);
  }
  sim::Scenario scenario;
  if (!g_rec.scenario.empty()) {
    auto f = formats::ReadScenarioToml(g_rec.scenario);
    if (!f) {
      std::cerr << "tensorcal record-sim: " << f.error() << "\n";
      return 1;
    }
    scenario = f->scenario;
  }
  rig::RigConfig rig;
  rig.last_channel = 11;
  rig.rate_hz = g_rec.rate;
  rig.baseline_m = scenario.baseline_m;
  std::string why;
  if (!rig.IsValid(&why)) {
    std::cerr << "tensorcal record-sim: " << why << "\n";
    return 1;
  }
  auto w = capture::CaptureWriter::Create(g_rec.out, RecordSimHeader(rig));
  if (!w) {
    std::cerr << "tensorcal record-sim: " << w.error() << "\n";
    return 1;
  }
  drivers::adc::SimAdcOptions so;
  so.adc.first_channel = 0;
  so.adc.last_channel = 11;
  so.adc.rate_hz = g_rec.rate;
  so.scenario = scenario;
  so.real_time = false;
  so.seed = g_rec.seed;
  so.attitude = [](double t) {
    const calib::Vec3 a = AttitudeDeg(t) * calib::kDeg;
    return calib::AttitudeMatrix(a.x(), a.y(), a.z());
  };
  auto adc = drivers::adc::MakeSimAdc(so);
  if (Status s = adc->Start(); !s) {
    std::cerr << "tensorcal record-sim: " << s.error() << "\n";
    return 1;
  }
  (*w)->Add(capture::EventRecord(At(0), R"({"event":"record-sim start"})"));
  if (Status s = RecordSimBlocks(adc.get(), scenario, w->get()); !s) {
    std::cerr << "tensorcal record-sim: " << s.error() << "\n";
    return 1;
  }
  (*w)->Add(capture::EventRecord(At(g_rec.seconds), R"({"event":"record-sim end"})"));
  if (Status s = (*w)->Flush(); !s) {
    std::cerr << "tensorcal record-sim: " << s.error() << "\n";
    return 1;
  }
  std::cerr << "wrote " << g_rec.out << " (" << (*w)->bytes_written() << " bytes)\n";
  return 0;
}

// Shows one stream line: one compact line per TENSOR, every other line (VERSION,
// SESSION, CALIBRATION, STATUS, ONLINE, DROPPED) as it comes. True: stop now.
class LineViewer {
 public:
  bool Show(const std::string& text) {
    const nlohmann::json j = nlohmann::json::parse(text, nullptr, false);
    if (!j.is_object()) return false;
    if (j["class"] == "TENSOR") {
      if (tensors_++ % g_str.every == 0) {
        std::printf(
            "%s  tmi %9.2f nT  Bxx %9.2f Bxy %9.2f Bxz %9.2f Byx %9.2f Byy %9.2f Byz "
            "%9.2f nT/m  %s\n",
            j["time"].get<std::string>().c_str(), j["tmi"].get<double>(),
            j["Bxx"].get<double>(), j["Bxy"].get<double>(), j["Bxz"].get<double>(),
            j["Byx"].get<double>(), j["Byy"].get<double>(), j["Byz"].get<double>(),
            j["calibration"].get<std::string>().empty() ? "(raw)" : "(calibrated)");
      }
      if (after_ >= 0 && ++after_ > g_str.after) return true;
    } else if (j["class"] != "TMI") {
      std::printf("%s\n", j.dump().c_str());
      if (j["class"] == "CALIBRATION" && g_str.after >= 0) after_ = 0;
    }
    std::fflush(stdout);
    return false;
  }

 private:
  int tensors_ = 0, after_ = -1;
};

// `tensorcal stream --mqtt HOST:PORT --rig ID`: the same view of a remote rig,
// from its topics tensorcal/ID/# (retained ones first: its last status,
// session, calibration and whether it is online).
// --mqtt: HOST:PORT, or a whole broker URL as [mqtt] broker takes it.
std::string StreamBrokerUrl() {
  return g_str.mqtt.find("://") != std::string::npos
             ? g_str.mqtt
             : (g_str.ca_file.empty() ? "mqtt://" : "mqtts://") + g_str.mqtt;
}

// The client's network loop until *stop or --seconds, reconnecting after a failure.
void PumpMqtt(mosquitto* m, const std::string& url, const bool* stop) {
  const auto end =
      std::chrono::steady_clock::now() + std::chrono::duration<double>(g_str.seconds);
  while (!*stop && (g_str.seconds <= 0 || std::chrono::steady_clock::now() < end)) {
    if (int rc = mosquitto_loop(m, 200, 1); rc != MOSQ_ERR_SUCCESS) {
      std::cerr << "tensorcal stream: " << url << ": " << mosquitto_strerror(rc)
                << "; reconnecting\n";
      std::this_thread::sleep_for(std::chrono::seconds(1));
      mosquitto_reconnect(m);
    }
  }
}

int RunStreamMqtt() {
  const std::string url = StreamBrokerUrl();
  auto addr = daemon::ParseBroker(url);
  if (!addr || g_str.rig.empty()) {
    std::cerr << "tensorcal stream: " << (addr ? "--mqtt needs --rig ID" : addr.error())
              << "\n";
    return 1;
  }
  std::string user, password;
  if (!g_str.credentials_file.empty()) {
    if (Status s = daemon::ReadMqttCredentials(g_str.credentials_file, &user, &password);
        !s) {
      std::cerr << "tensorcal stream: " << s.error() << "\n";
      return 1;
    }
  }
  mosquitto_lib_init();
  struct State {
    LineViewer viewer;
    std::string topic;
    bool stop = false;
  } st{{}, "tensorcal/" + g_str.rig + "/#"};
  mosquitto* m = mosquitto_new(nullptr, true, &st);
  mosquitto_connect_callback_set(m, [](mosquitto* m, void* p, int rc) {
    if (rc == 0)
      mosquitto_subscribe(m, nullptr, static_cast<State*>(p)->topic.c_str(), 1);
  });
  mosquitto_message_callback_set(
      m, [](mosquitto*, void* p, const mosquitto_message* msg) {
        auto* s = static_cast<State*>(p);
        s->stop =
            s->stop || s->viewer.Show(std::string(static_cast<const char*>(msg->payload),
                                                  static_cast<size_t>(msg->payloadlen)));
      });
  if (!user.empty()) mosquitto_username_pw_set(m, user.c_str(), password.c_str());
  if (addr->tls)
    mosquitto_tls_set(m, g_str.ca_file.c_str(), nullptr, nullptr, nullptr, nullptr);
  int rc = mosquitto_connect(m, addr->host.c_str(), addr->port, 30);
  if (rc != MOSQ_ERR_SUCCESS) {
    std::cerr << "tensorcal stream: cannot connect to " << url << ": "
              << (rc == MOSQ_ERR_ERRNO ? std::strerror(errno) : mosquitto_strerror(rc))
              << "\n";
    mosquitto_destroy(m);
    return 1;
  }
  PumpMqtt(m, url, &st.stop);
  mosquitto_disconnect(m);
  mosquitto_destroy(m);
  return 0;
}

// A stream client for the operator (see LineViewer).
int RunStream() {
  if (!g_str.mqtt.empty()) return RunStreamMqtt();
  const size_t colon = g_str.connect.rfind(':');
  if (colon == std::string::npos) {
    std::cerr << "tensorcal stream: --connect expects ADDRESS:PORT\n";
    return 1;
  }
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<uint16_t>(std::atoi(g_str.connect.c_str() + colon + 1)));
  if (inet_pton(AF_INET, g_str.connect.substr(0, colon).c_str(), &a.sin_addr) != 1 ||
      connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0) {
    std::cerr << "tensorcal stream: cannot connect to " << g_str.connect << ": "
              << std::strerror(errno) << "\n";
    close(fd);
    return 1;
  }
  const auto end =
      std::chrono::steady_clock::now() + std::chrono::duration<double>(g_str.seconds);
  std::string buf;
  LineViewer viewer;
  char b[65536];
  while (g_str.seconds <= 0 || std::chrono::steady_clock::now() < end) {
    const ssize_t n = recv(fd, b, sizeof b, 0);
    if (n <= 0) break;
    buf.append(b, static_cast<size_t>(n));
    for (size_t nl; (nl = buf.find('\n')) != std::string::npos; buf.erase(0, nl + 1)) {
      if (viewer.Show(buf.substr(0, nl))) {
        close(fd);
        return 0;
      }
    }
  }
  close(fd);
  return 0;
}

// The replay's options from the command line; false (and a message) on a bad one.
bool ReplayOptionsFromArgs(capture::ReplayOptions* o, std::string* cal_json) {
  o->decimate = g_rep.decimate;
  o->real_time = g_rep.real_time;
  if (auto f = drivers::tmi::ParseLineFormat(g_rep.tmi_format)) {
    o->tmi.format = *f;
  } else {  // "regex" has no --regex here, and a typo must not read as gsm19
    std::cerr << "tensorcal replay: --tmi-format " << g_rep.tmi_format
              << ": expected gsm19, g882 or regex\n";
    return false;
  }
  if (g_rep.format != "ndjson" && g_rep.format != "csv" && g_rep.format != "netcdf") {
    std::cerr << "tensorcal replay: --format " << g_rep.format
              << ": expected ndjson, csv or netcdf\n";
    return false;
  }
  if (g_rep.format == "netcdf" && g_rep.out == "-") {
    std::cerr << "tensorcal replay: --format netcdf needs --out FILE\n";
    return false;
  }
  if (g_rep.calibration.empty()) return true;
  auto c = formats::ReadCalibrationJson(g_rep.calibration);
  if (!c) {
    std::cerr << "tensorcal replay: " << c.error() << "\n";
    return false;
  }
  o->calibration = c->cal;
  o->calibration_id = c->created.empty() ? g_rep.calibration : c->created;
  *cal_json = formats::FormatCalibrationJson(*c);
  return true;
}

std::string Joined(const std::vector<std::string>& files) {
  std::string all;
  for (const std::string& f : files) all += (all.empty() ? "" : ", ") + f;
  return all;
}

void PrintReplaySummary(const capture::ReplaySummary& sum) {
  for (const std::string& w : sum.warnings)
    std::cerr << "tensorcal replay: warning: " << w << "\n";
  std::cerr << Joined(g_rep.captures) << ": " << sum.adc_blocks << " ADC blocks ("
            << sum.frames << " frames, " << sum.gaps << " gaps) → " << sum.tensors
            << " tensors; " << sum.tmi_lines << " magnetometer lines ("
            << sum.tmi_readings << " readings); " << sum.platform
            << " platform readings; " << sum.events << " events\n";
}

// The capture's rig, as the NetCDF file's "rig" attribute.
Result<std::string> CaptureRigJson(const std::string& path) {
  auto reader = capture::CaptureReader::OpenHeader(path);  // the header only
  if (!reader) return Error(reader.error());
  auto rig = rig::RigConfig::FromJson((*reader)->header_json(), path);
  if (!rig) return Error(rig.error());
  return rig->ToJson();
}

// Frames to a NetCDF file written beside --out and renamed over it when complete,
// so that a failed replay never leaves a file that looks whole.
int ReplayToNetcdf(const capture::ReplayOptions& o, const std::string& cal_json) {
  auto rig_json = CaptureRigJson(g_rep.captures.front());
  if (!rig_json) {
    std::cerr << "tensorcal replay: " << rig_json.error() << "\n";
    return 1;
  }
  rig::NetcdfOptions no;
  no.calibration_json = cal_json;
  no.calibration_id = o.calibration_id;
  no.rig_json = *rig_json;
  no.trajectory = std::filesystem::path(g_rep.captures.front()).stem().string();
  if (no.trajectory.empty()) no.trajectory = "tensorcal";
  no.source = "tensorcal " TENSORCAL_VERSION " replay of " + Joined(g_rep.captures);
  const std::string tmp = g_rep.out + ".part";
  auto w = rig::NetcdfWriter::Create(tmp, no);
  if (!w) {
    std::cerr << "tensorcal replay: " << w.error() << "\n";
    return 1;
  }
  Status written = Status::Ok();
  auto sum = capture::Replay(
      g_rep.captures, o, [](const std::string&) {},
      [&](std::span<const rig::TensorFrame> frames) {
        if (written) written = (*w)->Append(frames);
      });
  if (written) written = (*w)->Close();
  std::error_code ec;
  if (sum && written) std::filesystem::rename(tmp, g_rep.out, ec);
  if (!sum || !written || ec) {
    std::filesystem::remove(tmp, ec);
    std::cerr << "tensorcal replay: "
              << (!sum       ? sum.error()
                  : !written ? written.error()
                             : g_rep.out + ": " + ec.message())
              << "\n";
    return 1;
  }
  PrintReplaySummary(*sum);
  return 0;
}

// Replayed text to --out (a temporary file renamed over it when complete) or to
// stdout, a chunk at a time: a day's NDJSON (400 bytes a frame) never sits in
// memory whole, and is not copied again each time a whole-file string regrows.
class TextOut {
 public:
  Status Open(const std::string& path) {
    if (path == "-") return Status::Ok();
    auto f = formats::AtomicFile::Create(path);
    if (!f) return Error(f.error());
    file_.emplace(std::move(*f));
    chunk_ = 1u << 20;
    return Status::Ok();
  }
  std::string* buffer() { return &buf_; }
  void MaybeFlush() {
    if (buf_.size() >= chunk_) Flush();
  }
  Status Finish() {
    Flush();
    if (written_ && file_) written_ = file_->Commit();
    return written_;
  }

 private:
  void Flush() {
    if (!file_) {
      std::cout << buf_;
    } else if (written_) {
      written_ = file_->Write(buf_);
    }
    buf_.clear();
  }
  std::optional<formats::AtomicFile> file_;  // none: stdout
  std::string buf_;
  size_t chunk_ = 1u << 16;
  Status written_ = Status::Ok();
};

// NDJSON (every record a line) or the tensor CSV (a frame a row), to --out or stdout.
int ReplayToText(const capture::ReplayOptions& o) {
  const bool csv = g_rep.format == "csv";
  TextOut out;
  if (Status s = out.Open(g_rep.out); !s) {
    std::cerr << "tensorcal replay: " << s.error() << "\n";
    return 1;
  }
  const auto flush = [&out] { out.MaybeFlush(); };
  Result<capture::ReplaySummary> sum = Error("");
  if (csv) {  // the tensor rows only: every other line is dropped
    *out.buffer() = rig::TensorCsvHeader();
    sum = capture::Replay(
        g_rep.captures, o, [](const std::string&) {},
        [&](std::span<const rig::TensorFrame> fs) {
          for (const rig::TensorFrame& f : fs) rig::AppendTensorCsvRow(f, out.buffer());
          flush();
        });
  } else {
    sum = capture::Replay(g_rep.captures, o, capture::TextSink{out.buffer(), flush});
  }
  if (!sum) {
    std::cerr << "tensorcal replay: " << sum.error() << "\n";
    return 1;
  }
  if (Status s = out.Finish(); !s) {
    std::cerr << "tensorcal replay: " << s.error() << "\n";
    return 1;
  }
  PrintReplaySummary(*sum);
  return 0;
}

// --targets: the daemon's live chain (rig::TargetChain) over the replayed frames,
// with the options the capture's header recorded ([targets], and the daemon's
// decimation, which --decimate overrides) and the calibration's noise.
Result<std::unique_ptr<rig::TargetChain>> ReplayChain(capture::ReplayOptions* o) {
  if (!o->calibration)
    return Error(
        "--targets needs --calibration: raw vectors would locate the sensors' "
        "own errors");
  auto reader = capture::CaptureReader::OpenHeader(g_rep.captures.front());
  if (!reader) return Error(reader.error());
  auto rig = rig::RigConfig::FromJson((*reader)->header_json(), g_rep.captures.front());
  if (!rig) return Error(rig.error());
  locate::Options chain;
  const nlohmann::json h =
      nlohmann::json::parse((*reader)->header_json(), nullptr, false);
  if (h.is_object() && h.contains("targets") && h["targets"].is_object()) {
    const nlohmann::json& t = h["targets"];
    chain.threshold_sigma = t.value("threshold_sigma", chain.threshold_sigma);
    chain.window_m = t.value("window_m", chain.window_m);
    chain.min_separation_m = t.value("min_separation_m", chain.min_separation_m);
    chain.max_depth_m = t.value("max_depth_m", chain.max_depth_m);
    if (!g_rep_decimate->count()) o->decimate = t.value("decimate", o->decimate);
  }
  chain.baseline_m = rig->baseline_m;
  std::array<double, 4> noise{};
  bool all = true;
  for (int n = 0; n < 4; ++n) {
    all = all && o->calibration->sensors[n].noise_nT.has_value();
    noise[n] = o->calibration->sensors[n].noise_nT.value_or(0);
  }
  if (all) chain.noise_nT = noise;
  rig::PositionTrackOptions track;  // the replay's own track's, as the daemon's
  if (auto g = capture::ReadGnssHeader((*reader)->header_json())) {
    track.stale_s = g->stale_s;
    track.heading_offset_deg = g->heading_offset_deg;
  }
  return std::make_unique<rig::TargetChain>(chain, rig->height_m.value_or(0.4), track);
}

int RunReplay() {
  capture::ReplayOptions o;
  std::string cal_json;
  if (!ReplayOptionsFromArgs(&o, &cal_json)) return 1;
  std::unique_ptr<rig::TargetChain> chain;
  if (!g_rep.targets.empty()) {
    auto c = ReplayChain(&o);
    if (!c) {
      std::cerr << "tensorcal replay: " << c.error() << "\n";
      return 1;
    }
    chain = std::move(*c);
    o.observe = [&chain](std::span<const rig::TensorFrame> f) { (void)chain->Add(f); };
    o.observe_fix = [&chain](const drivers::gnss::Tpv& t) { chain->AddFix(t); };
  }
  const int code =
      g_rep.format == "netcdf" ? ReplayToNetcdf(o, cal_json) : ReplayToText(o);
  if (code != 0 || !chain) return code;
  (void)chain->Finish();
  if (Status s = formats::WriteTargetsFile(g_rep.targets, chain->targets(),
                                           formats::TargetsFormat::kGeoJson);
      !s) {
    std::cerr << "tensorcal replay: " << s.error() << "\n";
    return 1;
  }
  std::cerr << "wrote " << g_rep.targets << " (" << chain->targets().size()
            << " targets)\n";
  return 0;
}

}  // namespace

void AddCaptureTools(CLI::App& app) {
  AddConsoleTool(app);  // the stream's other viewer: the web page
  g_str_cmd = app.add_subcommand("stream", "connect to tensorcald's stream and show it");
  g_str_cmd->add_option("--connect", g_str.connect, "ADDRESS:PORT")
      ->capture_default_str();
  g_str_cmd->add_option("--after-calibration", g_str.after,
                        "stop this many tensors after a CALIBRATION");
  g_str_cmd->add_option("--seconds", g_str.seconds, "stop after this long");
  g_str_cmd->add_option("--every", g_str.every, "show every n-th tensor")
      ->capture_default_str();
  g_str_cmd->add_option("--mqtt", g_str.mqtt,
                        "HOST:PORT of an MQTT broker: a remote rig");
  g_str_cmd->add_option("--rig", g_str.rig, "the remote rig's rig_id (with --mqtt)");
  g_str_cmd->add_option("--ca-file", g_str.ca_file, "CA (PEM): TLS to the broker");
  g_str_cmd->add_option("--credentials-file", g_str.credentials_file,
                        "a file with user:password (mode 0600)");
  g_rec_cmd = app.add_subcommand("record-sim",
                                 "record a capture of the simulated rig (deterministic)");
  g_rec_cmd->add_option("--out", g_rec.out, "capture file to create")->required();
  g_rec_cmd->add_option("--seconds", g_rec.seconds, "length")->capture_default_str();
  g_rec_rate = g_rec_cmd->add_option("--rate", g_rec.rate, "ADC frames per second")
                   ->capture_default_str();
  g_rec_cmd->add_option("--config", g_rec.config,
                        "a tensorcald config: record its simulated survey ([adc], [gnss] "
                        "sim, [geometry], [[sim.target]]; --rate, --scenario override)");
  g_rec_cmd->add_option("--seed", g_rec.seed, "noise seed")->capture_default_str();
  g_rec_cmd->add_option("--scenario", g_rec.scenario,
                        "scenario TOML (field, presets, noise)");
  g_rec_cmd->add_option("--gap-at", g_rec.gap_at,
                        "drop frames at this frame (an overrun)");

  g_rep_cmd = app.add_subcommand(
      "replay", "run the processing path over a capture (NDJSON, CSV, NetCDF)");
  g_rep_cmd
      ->add_option("--capture", g_rep.captures,
                   "capture file; several (a rotated capture's, in order) play as one")
      ->required();
  g_rep_cmd->add_option("--calibration", g_rep.calibration,
                        "calibration JSON (none: raw vectors)");
  g_rep_decimate =
      g_rep_cmd
          ->add_option("--decimate", g_rep.decimate, "ADC frames averaged per TENSOR")
          ->capture_default_str();
  g_rep_cmd->add_option("--targets", g_rep.targets,
                        "also run the target chain (as tensorcald's [targets]) and "
                        "write its GeoJSON here");
  g_rep_cmd->add_option("--tmi-format", g_rep.tmi_format, "gsm19 | g882")
      ->capture_default_str();
  g_rep_cmd->add_option("--out", g_rep.out, "output file, or - for stdout (not netcdf)")
      ->capture_default_str();
  g_rep_cmd
      ->add_option("--format", g_rep.format,
                   "ndjson (every record) | csv (tensor CSV) | netcdf (CF trajectory)")
      ->capture_default_str();
  g_rep_cmd->add_flag("--real-time", g_rep.real_time,
                      "pace the output as the capture was recorded");
}

int RunCaptureTools() {
  if (const int code = RunConsoleTool(); code >= 0) return code;
  if (g_str_cmd && *g_str_cmd) return RunStream();
  if (g_rec_cmd && *g_rec_cmd) return RunRecordSim();
  if (g_rep_cmd && *g_rep_cmd) return RunReplay();
  return -1;
}

}  // namespace tensorcal::cli
