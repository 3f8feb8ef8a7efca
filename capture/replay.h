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
#include "drivers/registry.h"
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
  // tmi: lines, readings and what was rejected, in file order; platform:
  // readings; commands: what was sent to the platform.
  std::vector<Record> adc, tmi, platform, events, commands, gnss;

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
std::unique_ptr<drivers::gnss::GnssSource> MakeReplayGnss(std::shared_ptr<Recording> r,
                                                          bool real_time);

// The capture header's "gnss" member, {"device":…,"stale_s":…}, which the
// daemon writes when a receiver is configured: TENSOR frames then carry their
// position, and the replay puts them there in the same way.
struct GnssHeader {
  std::string device;  // "gnss gpsd 127.0.0.1:2947"
  double stale_s = 2;
  double heading_offset_deg = 0;  // [gnss]: the rig's x axis from the course
};
std::optional<GnssHeader> ReadGnssHeader(const std::string& header_json);

// The capture at `path` as the device registry's Playback (the "replay" rows),
// read when a replay backend first opens, so a config that names a capture but
// plays none of it never reads the file. Belongs to the thread opening devices.
std::shared_ptr<drivers::Playback> CapturePlayback(std::string path);

struct ReplayOptions {
  std::optional<calib::Calibration> calibration;  // none: raw vectors
  std::string calibration_id;
  int decimate = 1;        // average this many ADC frames per TENSOR
  bool real_time = false;  // pace the records by their timestamps
  drivers::tmi::ParserOptions tmi;
  // Every block's TENSOR frames also go here, whatever the output (the replay's
  // target chain; see cli/capture_tools.cc).
  std::function<void(std::span<const rig::TensorFrame>)> observe;
  // Every receiver report too, in file order with the blocks (the target chain
  // places frames between the reports on either side, as the daemon's does).
  std::function<void(const drivers::gnss::Tpv&)> observe_fix;
};

struct ReplaySummary {
  uint64_t adc_blocks = 0, frames = 0, tensors = 0, gaps = 0;
  uint64_t tmi_lines = 0, tmi_readings = 0, platform = 0, events = 0;
  uint64_t tmi_rejected = 0;  // kTmiRejected records (the driver said why)
  uint64_t commands = 0;      // kPlatformCommand records
  uint64_t gnss = 0;          // kGnssTpv records
  std::vector<std::string> warnings;
};

// Replays every record in file order and writes one NDJSON line each to sink,
// with the formatters and the clock of the daemon's stream: t counts from the
// first TENSOR frame, and lines before it have none. So a capture the daemon
// wrote from its start replays to the TMI lines it streamed, byte for byte
// (a rotated capture's later files start their own clock, unless they are
// replayed after the earlier ones, below). With `frames` set, the TENSOR frames go
// there instead (a block's at a time, for a writer that takes frames: NetCDF, CSV)
// and sink gets the other lines. A capture whose header names a receiver
// (ReadGnssHeader) gives every frame its position from the TPV records before it
// in the file, as the daemon did.
using FrameSink = std::function<void(std::span<const rig::TensorFrame>)>;
Result<ReplaySummary> Replay(const std::string& path, const ReplayOptions& options,
                             const std::function<void(const std::string&)>& sink,
                             const FrameSink& frames = {});
// The same lines appended to *text, each with its '\n', and `written` called
// after each line or block of lines (to write the buffer out when it is large):
// no copy and no call per line, the path of `tensorcal replay`'s own output.
struct TextSink {
  std::string* text;
  std::function<void()> written;
};
// Several captures, in the order given, as one stream: the files a daemon rotated
// (a day of them, say) replay with one clock, one averaging and one processing
// state, as the daemon streamed them, and a hole between two files is a gap.
// Every file must have the first one's rig.
Result<ReplaySummary> Replay(std::span<const std::string> paths,
                             const ReplayOptions& options,
                             const std::function<void(const std::string&)>& sink,
                             const FrameSink& frames = {});
Result<ReplaySummary> Replay(std::span<const std::string> paths,
                             const ReplayOptions& options, const TextSink& text,
                             const FrameSink& frames = {});

}  // namespace tensorcal::capture
