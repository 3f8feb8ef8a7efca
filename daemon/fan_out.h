// FanOut: hands every stream line to every output (daemon/sink.h), in the order
// the outputs were added. The daemon's one way to publish.
//
//   FanOut out;
//   out.Add(std::make_unique<StreamSink>(std::move(server)));
//   out.Publish(LineClass::kTmi, r.at.utc_ns, rig::TmiLine(...));
//
// Threading: Publish() on the processing thread only (Sink's contract); Add()
// before the first Publish(). It owns its sinks; sinks() lends them to STATUS.
#pragma once

#include <memory>
#include <span>
#include <string>
#include <vector>

#include "daemon/sink.h"

namespace tensorcal::daemon {

class FanOut {
 public:
  void Add(std::unique_ptr<Sink> sink) { sinks_.push_back(std::move(sink)); }
  void Publish(std::span<const Line> lines);
  void Publish(LineClass cls, int64_t utc_ns, const std::string& json);
  // Sink::SetCalibration of every output.
  void SetCalibration(const std::string& id, const std::string& json);
  const std::vector<std::unique_ptr<Sink>>& sinks() const { return sinks_; }

 private:
  std::vector<std::unique_ptr<Sink>> sinks_;
};

}  // namespace tensorcal::daemon
