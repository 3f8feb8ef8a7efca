// The stream's lines, one formatter per class.
#include "rig/lines.h"

#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>

#include "formats/stream_json.h"
#include "rig/json_writer.h"

namespace tensorcal::rig {
namespace {

// {"class":CLS,"time":… — the opening every timed line shares.
JsonWriter& Open(JsonWriter& w, std::string_view cls, int64_t utc_ns) {
  char time[formats::kIsoTimeMax];
  return w.Begin().Key("class").Str(cls).Key("time").Str(formats::IsoTime(utc_ns, time));
}

void WritePart(JsonWriter& w, const PartState& p, bool device) {
  w.Key(p.key).Begin();
  if (device) w.Key("last_error").Str(p.last_error).Key("name").Str(p.name);
  if (!device) w.Key("dropped").Uint(p.dropped);
  w.Key("state").Str(p.state).End();
}

void WriteParts(JsonWriter& w, std::string_view key, std::vector<PartState> parts,
                bool device) {
  std::sort(parts.begin(), parts.end(),
            [](const PartState& a, const PartState& b) { return a.key < b.key; });
  w.Key(key).Begin();
  for (const PartState& p : parts) WritePart(w, p, device);
  w.End();
}

void WriteCounters(JsonWriter& w, std::vector<std::pair<std::string, uint64_t>> c) {
  std::sort(c.begin(), c.end());
  w.Key("counters").Begin();
  for (const auto& [k, v] : c) w.Key(k).Uint(v);
  w.End();
}

// "lat","lon","alt" (null without a fix),"fix","gnss_age_s"[,"gnss_stale":true]
void WritePosition(JsonWriter& w, const FramePosition& p) {
  if (p.fix >= 2) {
    w.Key("lat").Fixed(p.lat_deg, 8).Key("lon").Fixed(p.lon_deg, 8);
    if (std::isfinite(p.alt_m)) {
      w.Key("alt").Fixed(p.alt_m, 3);
    } else {  // a 2-D fix, or a 3-D one that gave no height
      w.Key("alt").Raw("null");
    }
  } else {
    w.Key("lat").Raw("null").Key("lon").Raw("null").Key("alt").Raw("null");
  }
  w.Key("fix").Int(p.fix).Key("gnss_age_s");
  if (std::isfinite(p.age_s)) {
    w.Fixed(p.age_s, 3);
  } else {  // no fix seen yet
    w.Raw("null");
  }
  if (p.stale) w.Key("gnss_stale").Bool(true);
}

// "temperature":{"source":…,"heads_C":[…],"temp_C":…,"out_of_range":…
//  [,"predicted_error_nT":…][,"warning":…]}
void WriteTemperature(JsonWriter& w, const std::optional<TemperatureReport>& t) {
  if (!t) return;
  w.Key("temperature").Begin().Key("source").Str(t->source).Key("heads_C").BeginArray();
  for (double c : t->heads_C) w.Fixed(c, 3);
  w.EndArray()
      .Key("temp_C")
      .Fixed(t->temp_C, 3)
      .Key("out_of_range")
      .Bool(t->out_of_range);
  if (t->predicted_error_nT) w.Key("predicted_error_nT").Fixed(*t->predicted_error_nT, 3);
  if (!t->warning.empty()) w.Key("warning").Str(t->warning);
  w.End();
}

}  // namespace

std::string VersionLine(std::string_view release) {
  JsonWriter w;
  w.Begin().Key("class").Str("VERSION").Key("release").Str(release);
  return w.Key("proto").Int(1).End().Take();
}

void AppendTensorLine(const TensorFrame& f, int64_t first_mono_ns, std::string* out) {
  JsonWriter w(out);  // straight into the caller's buffer: no string of its own
  w.Reserve(640);     // a TENSOR line with temperature and position is about 520 bytes
  Open(w, "TENSOR", f.utc_ns).Key("t").Fixed((f.mono_ns - first_mono_ns) / 1e9, 6);
  w.Key("seq").Uint(f.seq).Key("b").BeginArray();
  for (int a = 0; a < 3; ++a) w.Fixed(f.tensor.centre[a], 4);
  w.EndArray().Key("tmi").Fixed(f.tensor.tmi, 4).Key("G").BeginArray();
  for (int i = 0; i < 3; ++i) {
    w.BeginArray();
    for (int j = 0; j < 3; ++j) w.Fixed(f.tensor.g(i, j), 4);
    w.EndArray();
  }
  w.EndArray();
  const auto m = f.tensor.measured.ToArray();
  for (int j = 0; j < 6; ++j) w.Key(calib::kTensorNames[j]).Fixed(m[j], 4);
  w.Key("calibration").Str(f.calibration.str());
  if (f.gap_before) w.Key("gap").Bool(true).Key("gap_reason").Str(f.gap_reason);
  if (f.temp_C) w.Key("temp_C").Fixed(*f.temp_C, 3);
  if (f.temp_error_nT) w.Key("temp_predicted_error_nT").Fixed(*f.temp_error_nT, 3);
  if (f.temp_out_of_range) w.Key("temp_out_of_range").Bool(true);
  if (f.position) WritePosition(w, *f.position);
  w.End();
}

std::string TensorLine(const TensorFrame& f, int64_t first_mono_ns) {
  std::string s;
  AppendTensorLine(f, first_mono_ns, &s);
  return s;
}

std::string TmiLine(const TmiReport& r) {
  JsonWriter w;
  Open(w, "TMI", r.utc_ns);
  if (r.reading) {
    w.Key("field").Fixed(r.field_nT, 3).Key("quality").Int(r.quality);
  } else {
    w.Key("dropped").Str(r.dropped);
  }
  if (r.t) w.Key("t").Fixed(*r.t, 6);
  return w.End().Take();
}

std::string PlatformLine(const PlatformReport& p) {
  JsonWriter w;
  Open(w, "PLATFORM", p.utc_ns).Key("roll").Fixed(p.roll_deg, 4);
  w.Key("pitch").Fixed(p.pitch_deg, 4).Key("yaw").Fixed(p.yaw_deg, 4);
  return w.Key("status").Int(p.status).End().Take();
}

std::string PlatformCommandLine(const CommandReport& c) {
  JsonWriter w;
  Open(w, "COMMAND", c.utc_ns)
      .Key("device")
      .Str("platform")
      .Key("command")
      .Str(c.command);
  if (c.attitude_deg) {
    w.Key("roll")
        .Fixed(c.attitude_deg->x(), 4)
        .Key("pitch")
        .Fixed(c.attitude_deg->y(), 4);
    w.Key("yaw").Fixed(c.attitude_deg->z(), 4);
  }
  if (!c.error.empty()) w.Key("error").Str(c.error);
  return w.End().Take();
}

std::string SessionLine(std::string_view name, std::string_view state, uint64_t posture,
                        uint64_t of, std::string_view reason) {
  JsonWriter w;
  w.Begin().Key("class").Str("SESSION").Key("name").Str(name).Key("state").Str(state);
  w.Key("posture").Uint(posture).Key("of").Uint(of);
  if (!reason.empty()) w.Key("reason").Str(reason);
  return w.End().Take();
}

std::string TargetLine(const formats::TargetRecord& r, uint64_t seq) {
  nlohmann::ordered_json j;
  j["class"] = "TARGET";
  const nlohmann::ordered_json props =
      nlohmann::ordered_json::parse(formats::TargetPropertiesJson(r));
  for (const auto& [k, v] : props.items()) j[k] = v;
  j["lat"] = std::round(r.lat_deg * 1e8) / 1e8;  // 1 mm, as in the targets file
  j["lon"] = std::round(r.lon_deg * 1e8) / 1e8;
  j["seq"] = seq;
  return j.dump();
}

std::string CalibrationLine(std::string_view id, std::string_view method, bool pass,
                            std::span<const double> tmi_rmse_nT) {
  JsonWriter w;
  w.Begin().Key("class").Str("CALIBRATION").Key("id").Str(id).Key("method").Str(method);
  w.Key("verdict").Str(pass ? "pass" : "fail").Key("tmi_rmse_nT").BeginArray();
  for (double v : tmi_rmse_nT) w.Number(v);
  return w.EndArray().End().Take();
}

// A number, or null when it is not one (NaN: not known).
void FiniteOrNull(JsonWriter& w, double v, int decimals) {
  if (std::isfinite(v)) {
    w.Fixed(v, decimals);
  } else {
    w.Raw("null");
  }
}

// "gnss":{"driver":…,"state":…,"fix":…,"age_s":…,"latency_s":…,"satellites":…,
// "reports":…,"reconnects":…}
void WriteGnss(JsonWriter& w, const std::optional<GnssReport>& g) {
  if (!g) return;
  w.Key("gnss").Begin().Key("driver").Str(g->driver).Key("state").Str(g->state);
  w.Key("fix").Int(g->fix).Key("age_s");
  FiniteOrNull(w, g->age_s, 3);
  w.Key("latency_s");
  FiniteOrNull(w, g->latency_s, 3);
  w.Key("satellites");
  if (g->satellites >= 0) {
    w.Int(g->satellites);
  } else {
    w.Raw("null");
  }
  w.Key("reports").Uint(g->reports).Key("reconnects").Uint(g->reconnects).End();
}

// "clock":{"synchronised":…,"offset_s":…,"est_error_s":…,"max_error_s":…[,"warning":…]}
void WriteClock(JsonWriter& w, const std::optional<ClockReport>& c) {
  if (!c) return;
  w.Key("clock").Begin().Key("synchronised").Bool(c->synchronised);
  w.Key("offset_s").Fixed(c->offset_s, 9).Key("est_error_s").Fixed(c->est_error_s, 6);
  w.Key("max_error_s").Fixed(c->max_error_s, 6);
  if (!c->warning.empty()) w.Key("warning").Str(c->warning);
  w.End();
}

void WriteTargets(JsonWriter& w, const std::optional<TargetsReport>& t) {
  if (!t) return;
  w.Key("targets").Begin().Key("state").Str(t->state).Key("found").Uint(t->found);
  w.Key("updates").Uint(t->updates).Key("candidates").Uint(t->candidates);
  w.Key("rejected").Uint(t->rejected).Key("frames").Uint(t->frames);
  w.Key("skipped").Uint(t->skipped).Key("dropped").Uint(t->dropped);
  if (!t->last_rejected.empty()) w.Key("last_rejected").Str(t->last_rejected);
  w.End();
}

std::string StatusMembers(const StatusReport& s) {
  JsonWriter w;
  w.Begin().Key("session").Str(s.session).Key("calibration").Str(s.calibration);
  WriteParts(w, "devices", s.devices, true);
  WriteCounters(w, s.counters);
  WriteParts(w, "outputs", s.outputs, false);
  WriteTemperature(w, s.temperature);
  WriteGnss(w, s.gnss);
  WriteClock(w, s.clock);
  WriteTargets(w, s.targets);
  return w.End().Take();
}

std::string StatusLine(const StatusReport& s, const ClientReport& c) {
  JsonWriter w;
  w.Begin().Key("class").Str("STATUS").Key("calibration").Str(s.calibration);
  WriteClock(w, s.clock);
  WriteCounters(w, s.counters);
  WriteParts(w, "devices", s.devices, true);
  WriteGnss(w, s.gnss);
  WriteParts(w, "outputs", s.outputs, false);
  w.Key("session").Str(s.session);
  WriteTargets(w, s.targets);
  WriteTemperature(w, s.temperature);  // where the server's sorted members put it
  w.Key("client").Begin().Key("sent").Uint(c.sent);
  w.Key("dropped").Uint(c.dropped).Key("queued").Uint(c.queued).End();
  return w.Key("clients").Uint(c.clients).End().Take();
}

std::string DroppedLine(uint64_t lines) {
  JsonWriter w;
  return w.Begin().Key("class").Str("DROPPED").Key("lines").Uint(lines).End().Take();
}

std::string ErrorLine(std::string_view message) {
  JsonWriter w;
  return w.Begin().Key("class").Str("ERROR").Key("message").Str(message).End().Take();
}

std::string UnknownCommandLine() {
  return ErrorLine(R"(unknown command; send {"cmd":"status"})");
}

std::string CommandTooLongLine(size_t max_bytes) {
  return ErrorLine("line longer than " + std::to_string(max_bytes) +
                   " bytes: not a command");
}

std::string TooManyClientsLine(size_t max_clients) {
  return ErrorLine("too many clients (" + std::to_string(max_clients) + ")");
}

std::string EventLine(int64_t utc_ns, std::string_view text) {
  JsonWriter w;
  Open(w, "EVENT", utc_ns).Key("event");
  // A recorded event is JSON written by the daemon; anything else is kept as text.
  const nlohmann::json e = nlohmann::json::parse(text, nullptr, false);
  if (e.is_discarded()) {
    w.Str(text);
  } else {
    w.Raw(e.dump());
  }
  return w.End().Take();
}

}  // namespace tensorcal::rig
