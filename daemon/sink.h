// One output of tensorcald (the TCP stream, the rotated file, MQTT, NetCDF): the
// interface through which the output fan-out hands every stream line to it.
//
// A new output is one new file implementing Sink and declaring its row (its
// [section], its keys and its factory: daemon/sink_table.h), that row in
// SinkRows(), and its test; docs/extending.md, "Adding an output sink", works
// one through. Example, a sink that counts tensors:
//
//   class CountingSink final : public Sink {
//    public:
//     std::string_view name() const override { return "count"; }
//     void Publish(std::span<const Line> lines) override {
//       for (const Line& l : lines) n_ += l.cls == LineClass::kTensor;
//     }
//     SinkHealth Health() const override { return {}; }
//    private:
//     std::atomic<uint64_t> n_{0};
//   };
//
// The common mistake: doing I/O that can block inside Publish(). Publish() runs
// on the processing thread, between two ADC blocks; a sink whose peer can stall
// (a socket, a broker, a disk) must queue within a bound of its own, hand the
// lines to a thread it owns, and count what it drops.
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <string_view>

#include "rig/tensor_frame.h"

namespace tensorcal::daemon {

// The class member of a stream line (docs/stream.md), so a sink can route, decimate
// or retain without parsing the JSON.
enum class LineClass {
  kVersion,
  kTensor,
  kTmi,
  kPlatform,
  kSession,
  kCalibration,
  kStatus,
  kDropped,
  kError,
  kTarget,  // added last: a queued line's class byte keeps its meaning
};
inline constexpr size_t kLineClasses = static_cast<size_t>(LineClass::kTarget) + 1;

// One stream line. The text is exactly what the TCP stream sends, without the
// newline; it lives for the duration of the Publish() call only (copy what you
// keep).
struct Line {
  LineClass cls = LineClass::kTensor;
  int64_t utc_ns = 0;     // when it was measured (the frame's time, not "now")
  std::string_view json;  // one JSON object, no newline
  // A TENSOR line's frame, for outputs that write values rather than text
  // (NetCDF); null for other classes. Lives as long as json does.
  const rig::TensorFrame* frame = nullptr;
};

// What STATUS shows of a sink: "ok", or "failing: <why>", with the lines it lost.
struct SinkHealth {
  bool ok = true;
  std::string why;       // set when !ok: the last error, in words
  uint64_t dropped = 0;  // lines lost since start (queue full, peer gone, disk full)
};

class Sink {
 public:
  virtual ~Sink() = default;
  // The output's name in STATUS and the log ("stream", "file", "mqtt", "netcdf").
  virtual std::string_view name() const = 0;
  // Called on the processing thread with a block of lines in time order; must
  // not block (see above).
  virtual void Publish(std::span<const Line> lines) = 0;
  // Safe from any thread.
  virtual SinkHealth Health() const = 0;
  // The calibration in force changed (and once after the sink is opened): its
  // id and its JSON (calibration.json), "" before there is one. Called on the
  // processing thread before any frame the calibration corrected is published,
  // so a sink that keeps what corrected its data (NetCDF's attributes) can.
  virtual void SetCalibration(const std::string& id, const std::string& json) {
    (void)id;
    (void)json;
  }
};

}  // namespace tensorcal::daemon
