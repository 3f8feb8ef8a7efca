// Replaying a capture: backends for each device kind behind the same interfaces
// as the real drivers (for the daemon's driver = "replay"), and the replay
// engine of `tensorcal replay`, which runs the processing path over a capture.
// The same capture always gives the same output.
#pragma once

#include <functional>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "calib/calibrate.h"
#include "capture/capture.h"
#include "drivers/adc/adc.h"
#include "drivers/platform/platform.h"
#include "drivers/tmi/tmi.h"
#include "rig/rig_config.h"
#include "rig/tensor_frame.h"

namespace tensorcal::capture {

// The records of one capture, split by device, with pacing.
class Recording {
 public:
  static Result<std::shared_ptr<Recording>> Load(const std::string& path);
  const rig::RigConfig& rig() const { return rig_; }
  const std::vector<std::string>& warnings() const { return warnings_; }
  std::vector<Record> adc, tmi, platform, events;

 private:
  rig::RigConfig rig_;
  std::vector<std::string> warnings_;
};

// Devices that play a recording back: in real time (paced by the records'
// monotonic timestamps from the first Poll) or as fast as they are polled.
std::unique_ptr<drivers::adc::AdcDevice> MakeReplayAdc(std::shared_ptr<Recording> r,
                                                       bool real_time);
std::unique_ptr<drivers::tmi::TmiSource> MakeReplayTmi(
    std::shared_ptr<Recording> r, bool real_time,
    const drivers::tmi::ParserOptions& parser);
std::unique_ptr<drivers::platform::Platform> MakeReplayPlatform(
    std::shared_ptr<Recording> r);

struct ReplayOptions {
  std::optional<calib::Calibration> calibration;  // none: raw vectors
  std::string calibration_id;
  int decimate = 1;        // average this many ADC frames per TENSOR
  bool real_time = false;  // pace the records by their timestamps
  drivers::tmi::ParserOptions tmi;
};

struct ReplaySummary {
  uint64_t adc_blocks = 0, frames = 0, tensors = 0, gaps = 0;
  uint64_t tmi_lines = 0, tmi_readings = 0, platform = 0, events = 0;
  std::vector<std::string> warnings;
};

// Replays every record in file order and writes one NDJSON line each to sink;
// with `frames` set, the TENSOR frames go there instead (a block's at a time,
// for a writer that takes frames: NetCDF, CSV) and sink gets the other lines.
using FrameSink = std::function<void(std::span<const rig::TensorFrame>)>;
Result<ReplaySummary> Replay(const std::string& path, const ReplayOptions& options,
                             const std::function<void(const std::string&)>& sink,
                             const FrameSink& frames = {});

}  // namespace tensorcal::capture
