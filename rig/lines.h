// The stream's lines (docs/stream.md): one formatter per line class, the only code
// that builds a line the daemon sends or `tensorcal replay` writes, so the
// replay's output pins down what the daemon sends. All of them use JsonWriter.
//
//   sink.Publish(rig::TmiLine({.utc_ns = r.at.utc_ns, .field_nT = r.field_nT,
//                              .quality = r.quality}));
//
// Members are only ever ADDED at the end of a line (docs/stream.md#conventions: clients
// read by name, but tests and tools compare bytes), never renamed, reordered or
// reformatted.
#pragma once

#include <array>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "formats/targets_file.h"
#include "rig/tensor_frame.h"

namespace tensorcal::rig {

// {"class":"VERSION","release":RELEASE,"proto":1}
std::string VersionLine(std::string_view release);

// Times are ISO 8601 UTC with milliseconds (formats::IsoTime).

// {"class":"TENSOR","time":…,"t":…,"seq":…,"b":[…],"tmi":…,"G":[[…]…],
//  "Bxx":…,"Bxy":…,"Bxz":…,"Byx":…,"Byy":…,"Byz":…,"calibration":…[,"gap":true,
//  "gap_reason":…][,"temp_C":…[,"temp_predicted_error_nT":…]][,"temp_out_of_range":
//  true][,"lat":…,"lon":…,
//  "alt":…,"fix":…,"gnss_age_s":…[,"gnss_stale":true]]}; t counts from
//  first_mono_ns (the stream's first frame). lat, lon and alt are null when fix < 2.
std::string TensorLine(const TensorFrame& f, int64_t first_mono_ns);
// The same, appended to *out (the per-frame path reuses one string's capacity).
void AppendTensorLine(const TensorFrame& f, int64_t first_mono_ns, std::string* out);

struct TmiReport {
  int64_t utc_ns = 0;
  std::optional<double> t{};  // seconds on the stream's clock, when it has started
  bool reading = true;        // false: a line the parser rejected
  double field_nT = 0;        // when reading
  int quality = 0;            // when reading
  std::string dropped{};      // when !reading: why the line was rejected
};
// {"class":"TMI","time":…,"field":…,"quality":…[,"t":…]}, or for a rejected
// line {"class":"TMI","time":…,"dropped":WHY[,"t":…]}.
std::string TmiLine(const TmiReport& r);

struct PlatformReport {
  int64_t utc_ns = 0;
  double roll_deg = 0, pitch_deg = 0, yaw_deg = 0;
  int status = 0;  // status bits (docs/protocols.md#rotation-platform)
};
// {"class":"PLATFORM","time":…,"roll":…,"pitch":…,"yaw":…,"status":…}
std::string PlatformLine(const PlatformReport& p);

struct CommandReport {
  int64_t utc_ns = 0;
  std::string command{};                      // "move", "home", "stop"
  std::optional<calib::Vec3> attitude_deg{};  // move: where to (roll, pitch, yaw)
  std::string error{};                        // "" : the device accepted it
};
// A command sent to the platform, as `tensorcal replay` shows a capture's:
// {"class":"COMMAND","time":…,"device":"platform","command":…[,"roll":…,
//  "pitch":…,"yaw":…][,"error":…]}
std::string PlatformCommandLine(const CommandReport& c);

// {"class":"SESSION","name":…,"state":…,"posture":…,"of":…[,"reason":…]}; the
// reason (why a session failed) only when there is one.
std::string SessionLine(std::string_view name, std::string_view state, uint64_t posture,
                        uint64_t of, std::string_view reason = {});

// {"class":"CALIBRATION","id":…,"method":…,"verdict":"pass"|"fail","tmi_rmse_nT":[…]}
// tmi_rmse_nT: one per sensor.
std::string CalibrationLine(std::string_view id, std::string_view method, bool pass,
                            std::span<const double> tmi_rmse_nT);

// A buried target found (docs/targets.md): {"class":"TARGET", then the targets
// file's properties (id, time, depth_m, moment_Am2, sigma_east_m, sigma_north_m,
// sigma_depth_m, snr, dipolarity, calibration, …), "lat":…,"lon":…,"seq":…}.
// seq counts TARGET lines; a target seen again by a later pass comes again with
// its id and more passes.
std::string TargetLine(const formats::TargetRecord& r, uint64_t seq);

// What STATUS says of one device or output: "ok", or what went wrong.
struct PartState {
  std::string key{};         // "adc", "tmi", "platform"; "stream", "file", "capture"
  std::string name{};        // the backend ("adc sim"); empty for an output
  std::string state{};       // "ok", "unplugged", "error: …", "failing: …"
  std::string last_error{};  // the last error seen, even after recovery ("" : none)
  uint64_t dropped = 0;      // outputs: lines or records lost
};
// STATUS's `temperature`, when a temperature source is configured.
struct TemperatureReport {
  std::string source{};                           // "adc"
  std::array<double, calib::kSensors> heads_C{};  // smoothed, per head
  double temp_C = 0;                              // their mean
  bool out_of_range = false;  // an extrapolation to flag (TensorFrame's)
  std::string warning{};      // what is out of range, when it is
  // The temperature model's predicted error at the heads' temperatures, nT, when
  // its coefficients have σ (an added member of STATUS's temperature).
  std::optional<double> predicted_error_nT{};
};
// STATUS's `gnss`, when a receiver is configured.
struct GnssReport {
  std::string driver{};  // "gpsd"
  // "ok", "no_fix" (none yet, or the receiver lost it), "stale" (the newest fix
  // is older than [gnss] stale_s, or arrived that late), "disconnected: WHY".
  std::string state{};
  int fix = 0;              // of the newest report: 0/1 none, 2 2-D, 3 3-D
  double age_s = 0;         // now minus the newest fix's time (NaN: none yet)
  double latency_s = 0;     // the newest report's arrival minus its fix time
  int satellites = -1;      // used in the fix (-1: not known; null)
  uint64_t reports = 0;     // TPV reports read
  uint64_t reconnects = 0;  // to the server, after the first connection
};
// STATUS's `clock` (docs/timing.md): the system clock's synchronisation as the kernel
// states it (ntp_adjtime), which the TENSOR lines' times rest on.
struct ClockReport {
  bool synchronised = false;
  double offset_s = 0, est_error_s = 0, max_error_s = 0;
  std::string warning{};  // when not synchronised
};
// STATUS's `targets`, when [targets] enabled: the live chain (docs/targets.md).
struct TargetsReport {
  // "ok"; "waiting: no calibration" / "no fix" / "no heading" while the frames
  // can give no target, with the reason in words.
  std::string state{};
  uint64_t found = 0;           // targets reported (an update is not a new one)
  uint64_t updates = 0;         // targets seen again by a later pass
  uint64_t candidates = 0;      // peaks that reached a fit
  uint64_t rejected = 0;        // fits refused (too deep, above ground, …)
  uint64_t frames = 0;          // frames the chain took
  uint64_t skipped = 0;         // frames it could not use (no calibration, fix, heading)
  uint64_t dropped = 0;         // frames lost because the chain fell behind
  std::string last_rejected{};  // why the last candidate was refused ("" : none)
};
struct StatusReport {
  std::string session = "idle";
  std::string calibration{};
  std::vector<PartState> devices{};
  std::vector<PartState> outputs{};
  std::vector<std::pair<std::string, uint64_t>> counters{};  // in this order
  std::optional<TemperatureReport> temperature{};
  std::optional<GnssReport> gnss{};
  std::optional<ClockReport> clock{};
  std::optional<TargetsReport> targets{};
};
struct ClientReport {
  uint64_t sent = 0, dropped = 0, queued = 0, clients = 0;
};
// The daemon's members of a STATUS line as one JSON object:
// {"session":…,"calibration":…,"devices":{…},"counters":{…},"outputs":{…}
//  [,"temperature":{"source":…,"heads_C":[…],"temp_C":…,"out_of_range":…
//  [,"predicted_error_nT":…][,"warning":…]}][,"gnss":{"driver":…,"state":…,"fix":…,"age_s":…,
//  "latency_s":…,"satellites":…,"reports":…,"reconnects":…}][,"clock":{
//  "synchronised":…,"offset_s":…,"est_error_s":…,"max_error_s":…[,"warning":…]}]
//  [,"targets":{"state":…,"found":…,"updates":…,"candidates":…,"rejected":…,
//  "frames":…,"skipped":…,"dropped":…[,"last_rejected":…]}]}.
std::string StatusMembers(const StatusReport& s);
// The whole line, as the stream sends it today (members sorted by name, as the
// server's JSON round trip left them): {"class":"STATUS","calibration":…,
// [,"clock":{…}],"counters":{…},"devices":{…}[,"gnss":{…}],"outputs":{…},
// "session":…[,"targets":{…}][,"temperature":{…}],
// "client":{…},"clients":N}
std::string StatusLine(const StatusReport& s, const ClientReport& c);

// {"class":"DROPPED","lines":N}
std::string DroppedLine(uint64_t lines);
// {"class":"ERROR","message":…}
std::string ErrorLine(std::string_view message);
// The ERROR lines of the stream server, with their words:
// "unknown command; send {\"cmd\":\"status\"}",
std::string UnknownCommandLine();
// "line longer than N bytes: not a command" (N: the longest command read),
std::string CommandTooLongLine(size_t max_bytes);
// "too many clients (N)", sent to a client refused by the client cap.
std::string TooManyClientsLine(size_t max_clients);
// {"class":"EVENT","time":…,"event":E}: E is the recorded JSON (normalised), or
// the text as a string when it is not JSON.
std::string EventLine(int64_t utc_ns, std::string_view text);

}  // namespace tensorcal::rig
