// The daemon's parts, each built in-process against the simulated backends (no
// fork): the fan-out, the status board, the device set, the rotating capture,
// and the whole daemon over a real loopback socket.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <spdlog/sinks/ringbuffer_sink.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <thread>

#include "capture/capture.h"
#include "capture/replay.h"
#include "daemon/daemon.h"
#include "daemon/device_set.h"
#include "daemon/error_throttle.h"
#include "daemon/fan_out.h"
#include "daemon/file_sink.h"
#include "daemon/rotating_capture.h"
#include "daemon/status_board.h"
#include "formats/scenario_toml.h"
#include "rig/lines.h"
#include "rig/processor.h"
#include "stream_client.h"
#include "temp_dir.h"
#include "tests/modbus_magnetometer.h"
#include "tests/sim_helpers.h"
#include "tmpfs.h"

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

// A slow consumer makes the queue drop blocks; the next block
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
  cap.AddAdc(b);
  std::this_thread::sleep_for(std::chrono::milliseconds(1100));  // a flush is due
  cap.Tick();
  EXPECT_TRUE(cap.Health().ok) << cap.Health().why;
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

// One line per period, then one that counts what it held back.
TEST(ErrorThrottle, SaysAnErrorOncePerPeriodWithACountOfTheRest) {
  ErrorThrottle t(60);
  const auto t0 = Clock::now();
  EXPECT_EQ(t.Note("disk full", t0), "disk full");
  for (int k = 1; k <= 4786; ++k)  // the issue's 4787 lines in 20 s
    EXPECT_FALSE(t.Note("disk full", t0 + std::chrono::milliseconds(4 * k)));
  EXPECT_EQ(t.held(), 4786u);
  EXPECT_EQ(t.Note("disk full", t0 + std::chrono::seconds(61)),
            "disk full (and 4786 more errors since the last line)");
  EXPECT_EQ(t.held(), 0u);
}

// A 3 MB tmpfs, filled: the capture fails without holding what it cannot write
// (its buffer stays bounded under 50 MB of blocks), logs once per period with a
// count, and once space returns opens a new file whose first block is a gap.
TEST(RotatingCapture, AFullDiskIsBoundedCountedAndRecoveredFrom) {
  testing::TempDir dir("parts");
  testing::Tmpfs disk(dir.path() / "disk", "3m");
  if (!disk.ok()) GTEST_SKIP() << "cannot mount a tmpfs here: " << disk.error();
  struct KeptLog {  // the log lines, and the usual logger back at the end
    std::shared_ptr<spdlog::sinks::ringbuffer_sink_mt> ring =
        std::make_shared<spdlog::sinks::ringbuffer_sink_mt>(1000);
    std::shared_ptr<spdlog::logger> before = spdlog::default_logger();
    KeptLog() { spdlog::set_default_logger(std::make_shared<spdlog::logger>("t", ring)); }
    ~KeptLog() { spdlog::set_default_logger(before); }
  } log;
  RotatingCapture cap({.folder = (dir.path() / "disk").string(),
                       .retry_s = 0.05,
                       .log_every_s = 0.5,
                       .flush_s = 0.01},
                      R"({"format":"tensorcal-capture/1"})");
  ASSERT_TRUE(cap.Open());
  drivers::adc::AdcBlock b;
  b.channels = 16;
  b.codes.assign(16 * 1000, 32768);  // 32 kB
  disk.Fill();
  size_t most = 0;
  const auto end = Clock::now() + std::chrono::milliseconds(1200);
  int blocks = 0;
  for (; Clock::now() < end || blocks < 1600; ++blocks) {  // >= 50 MB
    cap.AddAdc(b);
    cap.Tick();
    most = std::max(most, cap.buffered_bytes());
  }
  const SinkHealth h = cap.Health();
  EXPECT_FALSE(h.ok);
  EXPECT_THAT(h.why, HasSubstr("No space left on device"));
  EXPECT_GT(h.dropped, static_cast<uint64_t>(blocks) * 9 / 10);
  EXPECT_LT(most, size_t{2} << 20) << "bytes held while the disk was full";
  std::vector<std::string> lines = log.ring->last_formatted();
  const auto errors = std::count_if(lines.begin(), lines.end(), [](const std::string& l) {
    return l.find("capture: ") != std::string::npos &&
           l.find("No space") != std::string::npos;
  });
  EXPECT_GE(errors, 2);  // 1.2 s at one line per 0.5 s: two or three, not thousands
  EXPECT_LE(errors, 3);
  EXPECT_TRUE(std::any_of(lines.begin(), lines.end(), [](const std::string& l) {
    return l.find("more errors since the last line") != std::string::npos;
  }));
  disk.Free();
  std::this_thread::sleep_for(std::chrono::milliseconds(1100));  // retry_s
  cap.Tick();
  ASSERT_TRUE(cap.Health().ok) << cap.Health().why;
  cap.AddAdc(b);
  std::this_thread::sleep_for(std::chrono::milliseconds(20));  // flush_s
  cap.Tick();
  auto r = capture::CaptureReader::Open(cap.path());
  ASSERT_TRUE(r) << r.error();
  auto rec = (*r)->Next();
  ASSERT_TRUE(rec);
  EXPECT_TRUE(rec->adc.gap_before);
  EXPECT_THAT(rec->adc.gap_reason, HasSubstr("capture lost "));
  EXPECT_EQ(rec->adc.frames(), 1000u);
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
  testing::StreamClient c(d->port(), 0.02);
  ASSERT_TRUE(c.ok());
  std::map<std::string, nlohmann::json> seen;
  bool asked = false;
  for (auto until = Clock::now() + std::chrono::seconds(30);
       Clock::now() < until && !seen.count("STATUS");) {
    d->Step();
    for (std::string l; !(l = c.Line()).empty();) {
      const nlohmann::json j = nlohmann::json::parse(l);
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

// The records of every capture the daemon wrote under dir/captures, in order.
std::vector<std::string> Captures(const std::filesystem::path& dir) {
  std::vector<std::string> out;
  for (const auto& f : std::filesystem::directory_iterator(dir / "captures"))
    out.push_back(f.path().string());
  std::sort(out.begin(), out.end());
  return out;
}

// Steps the daemon and hands each stream line to `line` until it returns true
// or 60 s pass (a loaded machine, sanitizers).
bool StepUntil(Daemon& d, testing::StreamClient& c,
               const std::function<bool(const std::string&)>& line) {
  for (auto until = Clock::now() + std::chrono::seconds(60); Clock::now() < until;) {
    d.Step();
    for (std::string l = c.Line(); !l.empty(); l = c.Line()) {
      if (line(l)) return true;
    }
  }
  return false;
}

// The Modbus magnetometer's readings are records of their own,
// and what it sent that was no reading is kept with why; the capture replays
// to the TMI lines the daemon streamed, byte for byte, rejections included.
TEST(Daemon, AModbusMagnetometersCaptureReplaysToTheTmiLinesItStreamed) {
  testing::ModbusMagnetometer mag;
  mag.SetFloat(54321.25f, 95);
  testing::TempDir dir("parts");
  const std::string cfg = (dir.path() / "t.toml").string();
  std::ofstream(cfg) << "[daemon]\nstate_dir = \"" << dir.path().string()
                     << "\"\n[adc]\ndriver = \"sim\"\nrate_hz = 200\n"
                        "[platform]\ndriver = \"manual\"\n"
                        "[tmi]\ndriver = \"modbus\"\nendpoint = \"tcp://127.0.0.1:"
                     << mag.port()
                     << "\"\nfield_register = 10\n"
                        "[stream]\nlisten = \"127.0.0.1:0\"\n";
  auto d = std::make_unique<Daemon>(cfg);
  ASSERT_TRUE(d->Open());
  testing::StreamClient c(d->port(), 0.02);
  ASSERT_TRUE(c.ok());
  // The server sends VERSION once it holds the client: from then on the client
  // gets every line, the first reading included (the loop has not run yet).
  std::string version;
  for (auto until = Clock::now() + std::chrono::seconds(30);
       version.empty() && Clock::now() < until;)
    version = c.Line();
  ASSERT_THAT(version, HasSubstr(R"("class":"VERSION")"));
  std::vector<std::string> streamed;
  int readings = 0, dropped = 0, phase = 0;
  const bool done = StepUntil(*d, c, [&](const std::string& l) {
    if (l.find(R"("class":"TMI")") == std::string::npos) return false;
    streamed.push_back(l);
    const bool reading = l.find(R"("field":)") != std::string::npos;
    readings += reading;
    dropped += !reading;
    if (phase == 0 && readings >= 4) {
      mag.SetFloat(5000, 95);  // below the plausible range
      phase = 1;
    } else if (phase == 1 && dropped >= 3) {
      mag.Set(0x7fc00000u, 95);  // not a number
      phase = 2;
    } else if (phase == 2 && dropped >= 6) {
      mag.SetFloat(54000.5f, 97);  // good again
      phase = 3;
    }
    return phase == 3 && readings >= 8;
  });
  ASSERT_TRUE(done) << streamed.size() << " TMI lines";
  d.reset();  // flushes the capture
  const std::vector<std::string> files = Captures(dir.path());
  ASSERT_EQ(files.size(), 1u);
  uint64_t values = 0, rejected = 0, events = 0;
  auto r = capture::CaptureReader::Open(files[0]);
  ASSERT_TRUE(r) << r.error();
  while (auto rec = (*r)->Next()) {
    values += rec->type == capture::RecordType::kTmiReading;
    rejected += rec->type == capture::RecordType::kTmiRejected;
    events += rec->type == capture::RecordType::kEvent;
  }
  EXPECT_GE(values, 8u);
  EXPECT_GE(rejected, 6u);
  EXPECT_EQ(events, 0u);  // no reading hides in an event any more
  std::vector<std::string> replayed;
  capture::ReplayOptions o;
  o.decimate = 20;  // the daemon's: adc.rate_hz / stream.output_rate_hz
  auto sum = capture::Replay(files[0], o, [&](const std::string& l) {
    if (l.find(R"("class":"TMI")") != std::string::npos) replayed.push_back(l);
  });
  ASSERT_TRUE(sum) << sum.error();
  EXPECT_EQ(sum->tmi_readings, values);
  EXPECT_EQ(sum->tmi_rejected, rejected);
  ASSERT_GE(replayed.size(), streamed.size());  // the capture may hold a few more
  for (size_t k = 0; k < streamed.size(); ++k) EXPECT_EQ(replayed[k], streamed[k]) << k;
  EXPECT_THAT(streamed,
              ::testing::Contains(HasSubstr(
                  R"("dropped":"field 5000.000 nT outside 15000..120000 nT")")));
  EXPECT_THAT(streamed, ::testing::Contains(
                            HasSubstr(R"("dropped":"field is not a finite number")")));
}

// The platform's readings and every command sent to it are in the capture, and
// replay shows both (PLATFORM and COMMAND lines).
TEST(Daemon, ASessionsPlatformReadingsAndCommandsAreCapturedAndReplayed) {
  testing::TempDir dir("parts");
  const std::string cfg = (dir.path() / "t.toml").string();
  std::ofstream(cfg) << "[daemon]\nstate_dir = \"" << dir.path().string()
                     << "\"\n[adc]\ndriver = \"sim\"\nrate_hz = 200\n"
                        "[platform]\ndriver = \"sim\"\nendpoint = \"tcp://127.0.0.1:0\"\n"
                        "[tmi]\ndriver = \"sim\"\n"
                        "[stream]\nlisten = \"127.0.0.1:0\"\noutput_rate_hz = 20\n"
                        "[sampler]\nwindow_s = 0.5\nstill_hold_s = 0.2\n"
                        "[calibration]\nsession = \"s1\"\nplan = \"random:20\"\n";
  auto d = std::make_unique<Daemon>(cfg);
  ASSERT_TRUE(d->Open());
  testing::StreamClient c(d->port(), 0.02);
  ASSERT_TRUE(c.ok());
  Daemon::RequestReload();  // as SIGHUP: the named session starts
  std::string sessions;
  const bool moved = StepUntil(*d, c, [&](const std::string& l) {
    const nlohmann::json j = nlohmann::json::parse(l, nullptr, false);
    if (!j.is_object() || j.value("class", "") != "SESSION") return false;
    sessions += l + "\n";
    return j.value("state", "") == "posture";
  });
  ASSERT_TRUE(moved) << "the session sampled no posture: " << sessions;
  d.reset();
  const std::vector<std::string> files = Captures(dir.path());
  ASSERT_FALSE(files.empty());
  std::vector<std::string> commands, platform;
  auto sum = capture::Replay(files[0], {}, [&](const std::string& l) {
    if (l.find(R"("class":"COMMAND")") != std::string::npos) commands.push_back(l);
    if (l.find(R"("class":"PLATFORM")") != std::string::npos) platform.push_back(l);
  });
  ASSERT_TRUE(sum) << sum.error();
  ASSERT_GE(commands.size(), 1u);
  EXPECT_EQ(sum->commands, commands.size());
  EXPECT_THAT(
      commands[0],
      ::testing::MatchesRegex(R"(\{"class":"COMMAND","time":"[^"]+","device":"platform",)"
                              R"("command":"move","roll":-?[0-9.]+,"pitch":-?[0-9.]+,)"
                              R"("yaw":-?[0-9.]+\})"));
  EXPECT_GE(platform.size(), 1u);  // where it settled, read after the move
}

// Temperatures through the daemon: a simulated rig whose heads warm by 10 °C/s, the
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
                      << testing::kHeadDriftToml;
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
  testing::StreamClient c(d->port(), 0.02);
  ASSERT_TRUE(c.ok());
  std::vector<nlohmann::json> tensors;
  std::optional<nlohmann::json> status;
  bool asked = false;
  for (auto until = Clock::now() + std::chrono::seconds(60);
       Clock::now() < until && !status;) {
    d->Step();
    for (std::string l = c.Line(); !l.empty(); l = c.Line()) {
      nlohmann::json j = nlohmann::json::parse(l);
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
