// The daemon's parts, each built in-process against the simulated backends (no
// fork): the fan-out, the status board, the device set, the rotating capture,
// and the whole daemon over a real loopback socket.
#include <arpa/inet.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <thread>

#include "capture/capture.h"
#include "daemon/daemon.h"
#include "daemon/device_set.h"
#include "daemon/fan_out.h"
#include "daemon/file_sink.h"
#include "daemon/rotating_capture.h"
#include "daemon/status_board.h"
#include "formats/scenario_toml.h"
#include "rig/lines.h"
#include "rig/processor.h"
#include "temp_dir.h"

namespace tensorcal::daemon {
namespace {

using ::testing::HasSubstr;
using Clock = std::chrono::steady_clock;

// A sink that keeps what it was given.
class KeepingSink final : public Sink {
 public:
  explicit KeepingSink(std::string name) : name_(std::move(name)) {}
  std::string_view name() const override { return name_; }
  void Publish(std::span<const Line> lines) override {
    for (const Line& l : lines) got.emplace_back(l.cls, std::string(l.json));
  }
  SinkHealth Health() const override { return health; }
  std::vector<std::pair<LineClass, std::string>> got;
  SinkHealth health;

 private:
  std::string name_;
};

TEST(FanOut, EveryLineReachesEverySinkInOrder) {
  FanOut out;
  auto a = std::make_unique<KeepingSink>("a");
  auto b = std::make_unique<KeepingSink>("b");
  KeepingSink *pa = a.get(), *pb = b.get();
  out.Add(std::move(a));
  out.Add(std::move(b));
  const std::string t1 = "{\"n\":1}", t2 = "{\"n\":2}";
  const Line block[] = {{LineClass::kTensor, 1, t1}, {LineClass::kTensor, 2, t2}};
  out.Publish(block);
  out.Publish(LineClass::kTmi, 3, rig::DroppedLine(1));
  for (const KeepingSink* s : {pa, pb}) {
    ASSERT_EQ(s->got.size(), 3u) << s->name();
    EXPECT_EQ(s->got[0].second, t1);
    EXPECT_EQ(s->got[1].second, t2);
    EXPECT_EQ(s->got[2].first, LineClass::kTmi);
  }
}

TEST(StatusBoard, ShowsEveryDeviceWithItsLastErrorAndEveryOutput) {
  StatusBoard board;
  board.SetDevice("adc", "adc sim");
  board.SetDevice("platform", "platform modbus");
  board.DeviceError("platform", "platform: no reply from unit 1");
  board.DeviceState("platform", "ok");  // it came back; the error stays known
  KeepingSink file("file");
  file.health = {.ok = false, .why = "No space left on device", .dropped = 12};
  board.Watch(&file);
  board.Add(Counter::kFrames, 156);
  board.Add(Counter::kQueueDrops);
  const nlohmann::json j = nlohmann::json::parse(board.Members());
  EXPECT_EQ(j["devices"]["platform"]["state"], "ok");
  EXPECT_EQ(j["devices"]["platform"]["last_error"], "platform: no reply from unit 1");
  EXPECT_EQ(j["devices"]["adc"]["name"], "adc sim");
  EXPECT_EQ(j["outputs"]["file"]["state"], "failing: No space left on device");
  EXPECT_EQ(j["outputs"]["file"]["dropped"], 12);
  EXPECT_EQ(j["counters"]["frames"], 156);
  EXPECT_EQ(j["counters"]["queue_drops"], 1);
  board.Unwatch(&file);
  EXPECT_FALSE(nlohmann::json::parse(board.Members())["outputs"].contains("file"));
}

Config SimConfig(const std::filesystem::path& dir) {
  Config c;
  c.state_dir = dir.string();
  c.adc_driver = "sim";
  c.adc.first_channel = 0;
  c.adc.last_channel = 11;
  c.rig.last_channel = 11;
  c.tmi_driver = "sim";
  c.platform_driver = "manual";
  c.listen = "127.0.0.1:0";
  return c;
}

// Pops until a block (or the timeout).
std::optional<drivers::adc::AdcBlock> NextBlock(DeviceSet& d, double timeout_s = 10) {
  const auto until = Clock::now() + std::chrono::duration<double>(timeout_s);
  while (Clock::now() < until) {
    if (auto b = d.PopBlock()) return b;
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  return std::nullopt;
}

TEST(DeviceSet, StreamsTheSimulatedCardAndMagnetometer) {
  testing::TempDir dir("parts");
  StatusBoard board;
  auto d = DeviceSet::Open(SimConfig(dir.path()), &board);
  ASSERT_TRUE(d) << d.error();
  ASSERT_TRUE((*d)->Start());
  auto b = NextBlock(**d);
  ASSERT_TRUE(b);
  EXPECT_EQ(b->channels, 12);
  bool reading = false;
  for (auto until = Clock::now() + std::chrono::seconds(10);
       !reading && Clock::now() < until;) {
    reading = (*d)->PopReading().has_value();
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  EXPECT_TRUE(reading);
  const nlohmann::json j = nlohmann::json::parse(board.Members());
  EXPECT_EQ(j["devices"]["adc"]["name"], (*d)->adc_name());
  EXPECT_TRUE(j["devices"].contains("tmi"));
  EXPECT_TRUE(j["devices"].contains("platform"));
}

// Issue 10 item 2: a slow consumer makes the queue drop blocks; the next block
// that gets through carries the gap, and so does its TENSOR line.
TEST(DeviceSet, BlocksDroppedOnAFullQueueLeaveAGapMarker) {
  testing::TempDir dir("parts");
  StatusBoard board;
  auto d = DeviceSet::Open(SimConfig(dir.path()), &board, /*queue=*/4);
  ASSERT_TRUE(d) << d.error();
  ASSERT_TRUE((*d)->Start());
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));  // the loop "stalls"
  ASSERT_GT(board.Get(Counter::kQueueDrops), 0u);
  std::optional<drivers::adc::AdcBlock> gap;
  uint64_t expected_next = 0, missing = 0;
  for (int k = 0; k < 50 && !gap; ++k) {
    auto b = NextBlock(**d);
    ASSERT_TRUE(b);
    if (k > 0 && b->first_frame > expected_next) missing = b->first_frame - expected_next;
    expected_next = b->first_frame + b->frames();
    if (b->gap_before) gap = std::move(b);
  }
  ASSERT_TRUE(gap) << "no block carried the gap";
  EXPECT_THAT(gap->gap_reason, HasSubstr("dropped: the processing loop fell behind"));
  EXPECT_THAT(gap->gap_reason, HasSubstr(std::to_string(missing) + " frames"));
  rig::Processor proc(SimConfig(dir.path()).rig);
  std::vector<rig::TensorFrame> frames;
  proc.Process(*gap, &frames);
  ASSERT_FALSE(frames.empty());
  const nlohmann::json t = nlohmann::json::parse(rig::TensorLine(frames[0], 0));
  EXPECT_EQ(t["gap"], true);
  EXPECT_THAT(t["gap_reason"].get<std::string>(), HasSubstr("blocks ("));
}

TEST(RotatingCapture, ABigFileIsFollowedByANewOneThatReplaysOnItsOwn) {
  testing::TempDir dir("parts");
  const std::string header =
      R"({"format":"tensorcal-capture/1","rig":)" + rig::RigConfig().ToJson() + "}";
  RotatingCapture cap({.folder = dir.path().string(), .rotate_mb = 1e-4}, header);
  ASSERT_TRUE(cap.Open());
  drivers::adc::AdcBlock b;
  b.channels = 16;
  b.codes.assign(16 * 10, 32768);
  cap.Writer()->AddAdc(b);
  std::this_thread::sleep_for(std::chrono::milliseconds(1100));  // a flush is due
  ASSERT_TRUE(cap.Tick());
  ASSERT_EQ(cap.files().size(), 2u);
  EXPECT_NE(cap.files()[0], cap.files()[1]);
  EXPECT_EQ(cap.path(), cap.files()[1]);
  for (const std::string& f : cap.files()) {
    auto r = capture::CaptureReader::Open(f);
    ASSERT_TRUE(r) << r.error();
    EXPECT_EQ((*r)->header_json(), header);
  }
  auto first = capture::CaptureReader::Open(cap.files()[0]);
  auto rec = (*first)->Next();
  ASSERT_TRUE(rec);
  EXPECT_EQ(rec->adc.frames(), 10u);
}

TEST(FileSink, WritesTensorLinesOnlyAndRotatesBySize) {
  testing::TempDir dir("parts");
  const std::string path = (dir.path() / "stream.ndjson").string();
  FileSink sink({.path = path, .rotate_mb = 1e-4});
  const std::string tensor = std::string(120, 'x'), tmi = "{\"class\":\"TMI\"}";
  const Line lines[] = {{LineClass::kTensor, 0, tensor}, {LineClass::kTmi, 0, tmi}};
  sink.Publish(lines);
  ASSERT_EQ(sink.rotated().size(), 1u);
  std::ifstream in(sink.rotated()[0]);
  std::string all((std::istreambuf_iterator<char>(in)), {});
  EXPECT_EQ(all, tensor + "\n");
  EXPECT_TRUE(sink.Health().ok);
}

// A stream client on loopback: reads lines.
class Client {
 public:
  explicit Client(int port) {
    fd_ = socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(static_cast<uint16_t>(port));
    inet_pton(AF_INET, "127.0.0.1", &a.sin_addr);
    ok_ = connect(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0;
    timeval tv{0, 20000};
    setsockopt(fd_, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  }
  ~Client() { close(fd_); }
  bool ok() const { return ok_; }
  void Send(const std::string& s) { (void)!write(fd_, s.data(), s.size()); }
  // The next whole line, if one came within the receive timeout.
  std::optional<std::string> Line() {
    for (;;) {
      const size_t nl = buf_.find('\n');
      if (nl != std::string::npos) {
        std::string l = buf_.substr(0, nl);
        buf_.erase(0, nl + 1);
        return l;
      }
      char b[4096];
      const ssize_t n = recv(fd_, b, sizeof b, 0);
      if (n <= 0) return std::nullopt;
      buf_.append(b, static_cast<size_t>(n));
    }
  }

 private:
  int fd_ = -1;
  bool ok_ = false;
  std::string buf_;
};

// The capture through a Processor (as `tensorcal replay` does) with `cal`: the
// RMS of the TMI against the simulated 55 000 nT, over every output frame.
double ReplayTmiRms(const std::string& capture, const calib::Calibration& cal) {
  auto r = capture::CaptureReader::Open(capture);
  if (!r) return -1;
  auto rig = rig::RigConfig::FromJson((*r)->header_json(), capture);
  if (!rig) return -1;
  rig::Processor p(*rig, 20);
  p.SetCalibration(cal, "replayed");
  std::vector<rig::TensorFrame> frames;
  while (auto rec = (*r)->Next())
    if (rec->type == capture::RecordType::kAdcBlock) p.Process(rec->adc, &frames);
  double sq = 0;
  for (const rig::TensorFrame& f : frames) sq += std::pow(f.tensor.tmi - 55000, 2);
  return frames.empty() ? -1 : std::sqrt(sq / frames.size());
}

// The whole daemon in this process: Open, then Step as Run would, with a
// client on loopback; then its capture holds every frame STATUS counted.
TEST(Daemon, RunsInProcessAndStreamsTensorsStatusAndItsCapture) {
  testing::TempDir dir("parts");
  const std::string cfg = (dir.path() / "t.toml").string();
  std::ofstream(cfg) << "[daemon]\nstate_dir = \"" << dir.path().string()
                     << "\"\n[adc]\ndriver = \"sim\"\nrate_hz = 200\n"
                        "[platform]\ndriver = \"manual\"\n"
                        "[tmi]\ndriver = \"sim\"\n"
                        "[stream]\nlisten = \"127.0.0.1:0\"\n";
  auto d = std::make_unique<Daemon>(cfg);
  ASSERT_TRUE(d->Open());
  Client c(d->port());
  ASSERT_TRUE(c.ok());
  std::map<std::string, nlohmann::json> seen;
  bool asked = false;
  for (auto until = Clock::now() + std::chrono::seconds(30);
       Clock::now() < until && !seen.count("STATUS");) {
    d->Step();
    while (auto l = c.Line()) {
      const nlohmann::json j = nlohmann::json::parse(*l);
      // A reading before the first frame has no t (the stream's clock starts there).
      if (j["class"] == "TMI" && !seen.count("TENSOR")) continue;
      seen[j["class"].get<std::string>()] = j;
    }
    if (seen.count("TENSOR") && seen.count("TMI") && !asked) {
      c.Send("{\"cmd\":\"status\"}\n");
      asked = true;
    }
  }
  ASSERT_TRUE(seen.count("VERSION"));
  ASSERT_TRUE(seen.count("STATUS")) << "no STATUS";
  const nlohmann::json& s = seen["STATUS"];
  EXPECT_GT(s["counters"]["tensors"].get<uint64_t>(), 0u);
  for (const char* dev : {"adc", "tmi", "platform"})
    EXPECT_TRUE(s["devices"].contains(dev));
  EXPECT_EQ(s["outputs"]["stream"]["state"], "ok");
  EXPECT_TRUE(seen["TMI"].contains("t"));
  d.reset();  // flushes the capture
  uint64_t lines = 0, frames = 0;
  for (const auto& f : std::filesystem::directory_iterator(dir.path() / "captures")) {
    auto r = capture::CaptureReader::Open(f.path().string());
    ASSERT_TRUE(r) << r.error();
    while (auto rec = (*r)->Next()) {
      lines += rec->type == capture::RecordType::kTmiLine;
      frames += rec->adc.frames();
    }
  }
  EXPECT_GT(lines, 0u);
  EXPECT_GE(frames, s["counters"]["frames"].get<uint64_t>());  // every counted frame
}

// Issue 12 through the daemon: a simulated rig whose heads warm by 10 °C/s, the
// card's channels 12..15 carrying their temperatures, and a calibration with
// the sensors' true coefficients put in force. TENSOR lines carry temp_C as the
// profile has it, the compensated field stays at the true one while the
// uncompensated one drifts, the flag and STATUS's warning appear beyond the
// calibrated range, and a replay of the capture gives the same temp_C.
TEST(Daemon, TheHeadsTemperatureIsReadSmoothedAppliedFlaggedAndReplayed) {
  testing::TempDir dir("parts-temp");
  const std::string scen = (dir.path() / "warm.toml").string();
  std::ofstream(scen) << "presets = \"paper\"\n[noise]\nsensor_nT = 2\n"
                         "[temperature]\nreference_C = 20\nstart_C = 15\n"
                         "ramp_C_per_h = 36000\nhead_offset_C = [0, 1, -1, 2]\n"
                         "[[sensor]]\nid = 1\nscale_ppm_per_C = [30, -20, 25]\n"
                         "bias_nT_per_C = [0.8, -0.5, 0.3]\n"
                         "[[sensor]]\nid = 2\nscale_ppm_per_C = [-15, 35, 10]\n"
                         "bias_nT_per_C = [-0.6, 0.9, 0.2]\n"
                         "[[sensor]]\nid = 3\nscale_ppm_per_C = [20, 5, -30]\n"
                         "bias_nT_per_C = [0.4, 0.1, -0.9]\n"
                         "[[sensor]]\nid = 4\nscale_ppm_per_C = [8, 28, 18]\n"
                         "bias_nT_per_C = [1.0, -0.2, 0.5]\n";
  auto scenario = formats::ReadScenarioToml(scen);
  ASSERT_TRUE(scenario) << scenario.error();
  const sim::TemperatureProfile& tp = *scenario->scenario.temperature;
  const std::string cfg = (dir.path() / "t.toml").string();
  std::ofstream(cfg) << "[daemon]\nstate_dir = \"" << dir.path().string()
                     << "\"\n[adc]\ndriver = \"sim\"\nrate_hz = 200\nlast_channel = 15\n"
                     << "sim_scenario = \"" << scen << "\"\n"
                     << "[temperature]\nsource = \"adc\"\nchannels = [12, 13, 14, 15]\n"
                        "c_per_v = 100\nsmooth_s = 0.05\nmargin_C = 2\n"
                        "[platform]\ndriver = \"manual\"\n[tmi]\ndriver = \"sim\"\n"
                        "[stream]\nlisten = \"127.0.0.1:0\"\n";
  calib::Calibration cal;  // the true parameters, calibrated over 15..25 °C
  for (int n = 0; n < calib::kSensors; ++n)
    cal.sensors[n].params = scenario->scenario.sensors[n];
  cal.temperature = calib::TemperatureModel{.t0_C = 20, .min_C = 15, .max_C = 25};
  auto d = std::make_unique<Daemon>(cfg);
  ASSERT_TRUE(d->Open());
  d->UseCalibration(cal, "with-temperature");
  Client c(d->port());
  ASSERT_TRUE(c.ok());
  std::vector<nlohmann::json> tensors;
  std::optional<nlohmann::json> status;
  bool asked = false;
  for (auto until = Clock::now() + std::chrono::seconds(60);
       Clock::now() < until && !status;) {
    d->Step();
    while (auto l = c.Line()) {
      nlohmann::json j = nlohmann::json::parse(*l);
      if (j["class"] == "TENSOR") tensors.push_back(j);
      if (j["class"] == "STATUS") status = j;
    }
    // Past 40 °C, ask STATUS while the heads are out of range.
    if (!asked && !tensors.empty() && tensors.back().value("temp_C", 0.0) > 40) {
      c.Send("{\"cmd\":\"status\"}\n");
      asked = true;
    }
  }
  ASSERT_TRUE(status) << "no STATUS";
  d.reset();  // flushes the capture
  ASSERT_GT(tensors.size(), 20u);
  // Output frame seq ends with ADC frame 20·(seq+1) − 1 (200 Hz, 10 per second);
  // the 10-frame moving average is the profile 4.5 frames earlier.
  auto profile_mean = [&](uint64_t seq) {
    const double t = (20.0 * (seq + 1) - 1 - 4.5) / 200.0;
    double m = 0;
    for (int n = 0; n < calib::kSensors; ++n) m += tp.At(n, t) / calib::kSensors;
    return m;
  };
  std::map<uint64_t, std::string> streamed;  // seq → temp_C as sent
  double err_sq = 0;
  int flagged = 0;
  for (const nlohmann::json& j : tensors) {
    ASSERT_FALSE(j.contains("gap")) << "a lost block would shift the frame count";
    ASSERT_TRUE(j.contains("temp_C")) << j.dump();
    const uint64_t seq = j["seq"].get<uint64_t>();
    const double temp = j["temp_C"].get<double>();
    EXPECT_NEAR(temp, profile_mean(seq), 0.1) << "seq " << seq;
    streamed[seq] = j["temp_C"].dump();
    err_sq += std::pow(j["tmi"].get<double>() - 55000, 2);
    // Heads are the mean −1.5 … +1.5 °C; the range with its margin is 13..27 °C.
    const bool out = j.value("temp_out_of_range", false);
    if (temp + 1.5 > 27.1) {
      EXPECT_TRUE(out) << temp;
    } else if (temp + 1.5 < 26.9 && temp - 1.5 > 13.1) {
      EXPECT_FALSE(out) << temp;
    }
    flagged += out;
  }
  EXPECT_GT(flagged, 0);
  const double rms_with = std::sqrt(err_sq / tensors.size());
  EXPECT_LT(rms_with, 2.0) << "compensated TMI error, nT";
  // STATUS: per-head temperatures, the source and the warning.
  const nlohmann::json& st = (*status)["temperature"];
  EXPECT_EQ(st["source"], "adc");
  ASSERT_EQ(st["heads_C"].size(), 4u);
  EXPECT_GT(st["heads_C"][3].get<double>(), st["heads_C"][2].get<double>());
  EXPECT_TRUE(st["out_of_range"].get<bool>());
  EXPECT_THAT(st["warning"].get<std::string>(),
              HasSubstr("outside the calibrated range"));
  // The capture replayed: the same temp_C for every frame, and without the
  // temperature model the same frames drift away from the true field.
  std::string capture;
  for (const auto& f : std::filesystem::directory_iterator(dir.path() / "captures"))
    capture = f.path().string();
  const std::string out = (dir.path() / "replay.ndjson").string();
  ASSERT_EQ(std::system(("'" TENSORCAL_CLI "' replay --capture '" + capture +
                         "' --decimate 20 --out '" + out + "' >/dev/null 2>&1")
                            .c_str()),
            0);
  std::ifstream replayed(out);
  size_t same = 0;
  for (std::string line; std::getline(replayed, line);) {
    const nlohmann::json j = nlohmann::json::parse(line);
    if (j["class"] != "TENSOR" || !streamed.count(j["seq"].get<uint64_t>())) continue;
    EXPECT_EQ(j["temp_C"].dump(), streamed[j["seq"].get<uint64_t>()]);
    ++same;
  }
  EXPECT_EQ(same, streamed.size());
  calib::Calibration plain = cal;
  plain.temperature.reset();
  EXPECT_GT(ReplayTmiRms(capture, plain), 5 * rms_with);
  EXPECT_NEAR(ReplayTmiRms(capture, cal), rms_with, 0.5);
}

}  // namespace
}  // namespace tensorcal::daemon
