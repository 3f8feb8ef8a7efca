// Google Benchmark of the acquisition path: ADC block decoding and scaling,
// capture reading, and the processing path from codes to tensors (one core).
#include <benchmark/benchmark.h>
#include <unistd.h>

#include <cstdio>

#include "capture/capture.h"
#include "drivers/adc/decoder.h"
#include "drivers/adc/protocol.h"
#include "formats/stream_json.h"
#include "rig/lines.h"
#include "rig/processor.h"

namespace tensorcal {
namespace {

// 10 ms transfers of 16-channel frames at the card's full 250 kS/s aggregate
// rate: 156 frames, 4992 bytes each, fed as they arrive (not frame-aligned).
std::vector<uint8_t> Bytes(size_t frames, int channels) {
  std::vector<uint8_t> b(frames * channels * 2);
  for (size_t i = 0; i < b.size(); ++i) b[i] = static_cast<uint8_t>(i * 131 + 7);
  return b;
}

// Feeds the bytes in 4990-byte pieces: transfers that end inside frames and
// samples, as the card's may. Returns the frames decoded.
size_t FeedInPieces(drivers::adc::FrameDecoder& dec, const std::vector<uint8_t>& bytes,
                    std::vector<uint16_t>* codes) {
  size_t frames = 0;
  for (size_t at = 0; at < bytes.size(); at += 4990) {
    frames +=
        dec.Feed({bytes.data() + at, std::min<size_t>(4990, bytes.size() - at)}, codes);
  }
  return frames;
}

void BM_DecodeFrames(benchmark::State& state) {
  const int channels = static_cast<int>(state.range(0));
  const std::vector<uint8_t> bytes = Bytes(4096, channels);
  drivers::adc::FrameDecoder dec(channels);
  std::vector<uint16_t> codes;
  codes.reserve(bytes.size());
  size_t frames = 0;
  for (auto _ : state) {
    codes.clear();
    frames += FeedInPieces(dec, bytes, &codes);
    benchmark::DoNotOptimize(codes.data());
  }
  state.SetItemsProcessed(static_cast<int64_t>(frames));
}
BENCHMARK(BM_DecodeFrames)->Arg(12)->Arg(16);

void BM_DecodeAndScaleToNt(benchmark::State& state) {
  const int channels = 16;
  const std::vector<uint8_t> bytes = Bytes(4096, channels);
  drivers::adc::FrameDecoder dec(channels);
  std::vector<uint16_t> codes;
  codes.reserve(bytes.size());
  std::vector<double> nt(bytes.size());
  const std::vector<double> scale(16, 10000.0);
  size_t frames = 0;
  for (auto _ : state) {
    codes.clear();
    frames += FeedInPieces(dec, bytes, &codes);
    for (size_t i = 0; i < codes.size(); ++i) {
      nt[i] = drivers::adc::protocol::CodeToVolts(codes[i], 10.0) * scale[i % channels];
    }
    benchmark::DoNotOptimize(nt.data());
  }
  state.SetItemsProcessed(static_cast<int64_t>(frames));
}
BENCHMARK(BM_DecodeAndScaleToNt);

// A capture of `blocks` ADC blocks, made by the real writer, read back as bytes.
std::string CaptureBytes(int blocks, int frames) {
  const std::string header = rig::RigConfig().ToJson();
  char tmpl[] = "/tmp/tensorcal-bench-XXXXXX";
  const int fd = mkstemp(tmpl);
  close(fd);
  std::remove(tmpl);
  {
    auto w = capture::CaptureWriter::Create(tmpl, header);
    drivers::adc::AdcBlock b;
    b.channels = 16;
    b.codes.assign(static_cast<size_t>(frames) * 16, 32768);
    for (int k = 0; k < blocks; ++k) {
      b.first_frame = static_cast<uint64_t>(k) * frames;
      (*w)->Add(capture::AdcRecord(b));
    }
    if (Status s = (*w)->Flush(); !s) std::fprintf(stderr, "%s\n", s.error().c_str());
  }
  std::string out;
  {
    std::FILE* f = std::fopen(tmpl, "rb");
    char buf[1 << 16];
    size_t n;
    while ((n = std::fread(buf, 1, sizeof buf, f)) > 0) out.append(buf, n);
    std::fclose(f);
  }
  std::remove(tmpl);
  return out;
}

void BM_CaptureRead(benchmark::State& state) {
  const std::string bytes = CaptureBytes(1000, 156);  // 10 s at the full rate
  size_t frames = 0;
  for (auto _ : state) {
    auto r = capture::CaptureReader::FromBytes(bytes, "bench");
    while (auto rec = (*r)->Next()) frames += rec->adc.frames();
  }
  state.SetItemsProcessed(static_cast<int64_t>(frames));
  state.SetBytesProcessed(static_cast<int64_t>(state.iterations()) *
                          static_cast<int64_t>(bytes.size()));
}
BENCHMARK(BM_CaptureRead)->Unit(benchmark::kMillisecond);

// A 16-channel block at the card's full rate through p, again and again; the
// last block's frames.
std::vector<rig::TensorFrame> RunProcessor(benchmark::State& state, rig::Processor& p) {
  drivers::adc::AdcBlock b;
  b.channels = 16;
  b.codes.assign(156 * 16, 0);
  for (size_t i = 0; i < b.codes.size(); ++i)
    b.codes[i] = static_cast<uint16_t>(30000 + i % 5000);
  std::vector<rig::TensorFrame> out;
  out.reserve(256);
  size_t frames = 0;
  for (auto _ : state) {
    out.clear();
    p.Process(b, &out);
    frames += b.frames();
    benchmark::DoNotOptimize(out.data());
  }
  state.SetItemsProcessed(static_cast<int64_t>(frames));
  return out;
}

// Codes -> tensor with no calibration terms to speak of, averaging
// state.range(0) frames per output, frames stamped with calibration `id`.
void ProcessWithId(benchmark::State& state, const char* id) {
  rig::Processor p(rig::RigConfig(), static_cast<int>(state.range(0)));
  p.SetCalibration(calib::Calibration(), id);
  RunProcessor(state, p);
}

void BM_ProcessCodesToTensor(benchmark::State& state) { ProcessWithId(state, "bench"); }
BENCHMARK(BM_ProcessCodesToTensor)->Arg(1)->Arg(10);

// The same with an id as the daemon gives it (a calibration's creation time,
// 20 characters: longer than std::string's 15 in-place ones).
void BM_ProcessCodesToTensorTimestampId(benchmark::State& state) {
  ProcessWithId(state, "2026-12-13T04:05:06Z");
}
BENCHMARK(BM_ProcessCodesToTensorTimestampId)->Arg(1)->Arg(10);

// The same with the heads' temperatures: channels 12..15 read and
// smoothed over 10 s, and a calibration with a temperature model applied with
// them (Corrector(raw, head_temp_C)); beside BM_ProcessCodesToTensor above.
void BM_ProcessCodesToTensorWithTemperature(benchmark::State& state) {
  rig::RigConfig rig;
  rig.temperature.channel = {12, 13, 14, 15};
  rig::Processor p(rig, static_cast<int>(state.range(0)));
  calib::Calibration cal;
  for (calib::SensorCalibration& s : cal.sensors) {
    s.params.temp.scale_per_C = calib::Vec3(2e-5, -1e-5, 3e-5);
    s.params.temp.bias_nT_per_C = calib::Vec3(0.5, -0.3, 0.2);
  }
  cal.temperature = calib::TemperatureModel{.t0_C = 20, .min_C = 10, .max_C = 30};
  p.SetCalibration(cal, "bench");
  const std::vector<rig::TensorFrame> out = RunProcessor(state, p);
  if (!out.empty() && !out.back().temp_C) state.SkipWithError("no temperature");
}
BENCHMARK(BM_ProcessCodesToTensorWithTemperature)->Arg(1)->Arg(10);

// The TENSOR line as built before rig/lines.h (formats/stream_json.cc at
// ca4be90), kept here as the baseline that rig::TensorLine must not fall behind.
std::string BaselineTensorLine(const rig::TensorFrame& f, int64_t first_mono_ns) {
  auto num = [](std::string* s, double v, const char* fmt = "%.4f") {
    char b[48];
    std::snprintf(b, sizeof b, fmt, v);
    *s += b;
  };
  std::string s =
      "{\"class\":\"TENSOR\",\"time\":\"" + formats::IsoTime(f.utc_ns) + "\",\"t\":";
  num(&s, (f.mono_ns - first_mono_ns) / 1e9, "%.6f");
  s += ",\"seq\":" + std::to_string(f.seq) + ",\"b\":[";
  for (int a = 0; a < 3; ++a) {
    if (a) s += ',';
    num(&s, f.tensor.centre[a]);
  }
  s += "],\"tmi\":";
  num(&s, f.tensor.tmi);
  s += ",\"G\":[";
  for (int i = 0; i < 3; ++i) {
    s += i ? ",[" : "[";
    for (int j = 0; j < 3; ++j) {
      if (j) s += ',';
      num(&s, f.tensor.g(i, j));
    }
    s += ']';
  }
  s += ']';
  const auto m = f.tensor.measured.ToArray();
  for (int j = 0; j < 6; ++j) {
    s += ",\"";
    s += calib::kTensorNames[j];
    s += "\":";
    num(&s, m[j]);
  }
  s += ",\"calibration\":\"" + f.calibration.str() + "\"}";
  return s;
}

// Formatting a block's TENSOR lines: rig::TensorLine (arg 1) against the
// baseline (arg 0), side by side in the same run; the two must be identical.
void BM_FormatTensorLines(benchmark::State& state) {
  rig::Processor p(rig::RigConfig(), 1);
  drivers::adc::AdcBlock b;
  b.channels = 16;
  b.codes.assign(156 * 16, 0);
  for (size_t i = 0; i < b.codes.size(); ++i)
    b.codes[i] = static_cast<uint16_t>(30000 + (i * 7919) % 5000);
  b.at.utc_ns = 1'765'584'000'000'000'000;
  std::vector<rig::TensorFrame> frames;
  p.Process(b, &frames);
  for (const rig::TensorFrame& f : frames) {
    if (rig::TensorLine(f, 0) != BaselineTensorLine(f, 0)) state.SkipWithError("differ");
  }
  size_t n = 0;
  for (auto _ : state) {
    for (const rig::TensorFrame& f : frames) {
      std::string l = state.range(0) ? rig::TensorLine(f, 0) : BaselineTensorLine(f, 0);
      benchmark::DoNotOptimize(l.data());
      ++n;
    }
  }
  state.SetItemsProcessed(static_cast<int64_t>(n));
}
BENCHMARK(BM_FormatTensorLines)->Arg(0)->Arg(1);

}  // namespace
}  // namespace tensorcal

BENCHMARK_MAIN();
