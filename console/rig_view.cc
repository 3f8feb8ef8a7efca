// The console's view of one rig: the stream's lines graded for the page.
#include "console/rig_view.h"

#include <algorithm>
#include <cmath>
#include <regex>

namespace tensorcal::console {
namespace {

using nlohmann::json;

constexpr const char* kNotYet = "not connected yet";

std::string Str(const json& j, const char* key) {
  const auto it = j.find(key);
  return it != j.end() && it->is_string() ? it->get<std::string>() : std::string();
}

// j[key] as a T, or `otherwise` when j is no object, has no such member, or
// the member is of another type: a line from a broker may hold anything.
template <typename T>
T Get(const json& j, const char* key, T otherwise) {
  if (!j.is_object()) return otherwise;
  const auto it = j.find(key);
  if (it == j.end()) return otherwise;
  try {
    return it->get<T>();
  } catch (const json::exception&) {
    return otherwise;
  }
}

double Num(const json& j, const char* key, double otherwise = NAN) {
  const auto it = j.find(key);
  return it != j.end() && it->is_number() ? it->get<double>() : otherwise;
}

int Rank(const std::string& state) {
  return state == "fail" ? 2 : state == "warn" ? 1 : 0;
}

// A device's or output's state in STATUS, graded: "ok"; a device that is
// unplugged, failing, disconnected or in error fails; anything else is a warning.
std::string GradePart(const std::string& s) {
  if (s == "ok") return "ok";
  static const char* kFail[] = {"unplugged",    "error",  "failing",
                                "disconnected", "silent", "closed"};
  for (const char* f : kFail)
    if (s.rfind(f, 0) == 0) return "fail";
  return "warn";
}

// √(−I₁) of a gradient tensor, I₁ = GxxGyy + GyyGzz + GzzGxx − Gxy² − Gyz² − Gzx²
// (the symmetric part), nT/m; 0 when I₁ is positive (noise about zero), NaN when the
// tensor is not a 3×3 array of numbers.
double RootMinusI1(const json& g) {
  if (!g.is_array() || g.size() != 3) return NAN;
  double m[3][3];
  for (int i = 0; i < 3; ++i) {
    if (!g[i].is_array() || g[i].size() != 3) return NAN;
    for (int k = 0; k < 3; ++k) {
      if (!g[i][k].is_number()) return NAN;
      m[i][k] = g[i][k].get<double>();
    }
  }
  const double xy = (m[0][1] + m[1][0]) / 2, yz = (m[1][2] + m[2][1]) / 2,
               zx = (m[2][0] + m[0][2]) / 2;
  const double i1 = m[0][0] * m[1][1] + m[1][1] * m[2][2] + m[2][2] * m[0][0] - xy * xy -
                    yz * yz - zx * zx;
  return i1 <= 0 ? std::sqrt(-i1) : 0.0;
}

std::string Fixed(double v, int digits) {
  char b[64];
  std::snprintf(b, sizeof b, "%.*f", digits, v);
  return b;
}

}  // namespace

bool RigViewOptions::IsValid(std::string* error) const {
  if (!(chart_window_s >= 10)) return *error = "chart_window_s must be ≥ 10", false;
  if (!(chart_step_s > 0)) return *error = "chart_step_s must be > 0", false;
  if (!(track_step_m > 0)) return *error = "track_step_m must be > 0", false;
  if (track_points < 2) return *error = "track_points must be ≥ 2", false;
  if (!(status_stale_s > 0)) return *error = "status_stale_s must be > 0", false;
  if (!(disk_alarm_pct > 0 && disk_alarm_pct <= 100))
    return *error = "disk_alarm_pct must be in (0, 100]", false;
  if (queue_growth_statuses < 2)
    return *error = "queue_growth_statuses must be ≥ 2", false;
  return true;
}

RigView::RigView(std::string rig, RigViewOptions o)
    : rig_(std::move(rig)), o_(o), status_(nlohmann::json::object()) {
  Grade(0);
}

void RigView::AddPoint(std::deque<std::array<double, 2>>* s, double t, double v,
                       double now_s) {
  if (!std::isfinite(v)) return;
  if (!s->empty() && t - s->back()[0] < o_.chart_step_s) {
    s->back()[1] = v;  // the newest value of its step
  } else {
    s->push_back({t, v});
  }
  while (!s->empty() && s->front()[0] < now_s - o_.chart_window_s) s->pop_front();
}

void RigView::Feed(const std::string& line, double now_s) {
  const json j = json::parse(line, nullptr, false);
  if (!j.is_object() || !j.contains("class") || !j["class"].is_string()) {
    ++bad_lines_;
    return;
  }
  ++lines_;
  link_up_ = true;
  const std::string cls = j["class"];
  if (cls == "STATUS") {
    status_ = j;
    last_status_s_ = now_s;
    const json& outs = Get<json>(j, "outputs", json::object());
    if (outs.contains("mqtt")) {
      // The queue on disk: a member when the sink states it, else its words.
      uint64_t queued = 0;
      const json& m = outs["mqtt"];
      if (m.contains("queued") && m["queued"].is_number_unsigned()) {
        queued = m["queued"].get<uint64_t>();
      } else {
        std::smatch sm;
        const std::string st = Str(m, "state");
        if (std::regex_search(st, sm, std::regex(R"((\d+) lines queued)")))
          queued = std::stoull(sm[1]);
      }
      mqtt_queue_.push_back(queued);
      if (mqtt_queue_.size() > static_cast<size_t>(o_.queue_growth_statuses) + 1)
        mqtt_queue_.erase(mqtt_queue_.begin());
    }
    const json& counters = Get<json>(j, "counters", json::object());
    const uint64_t drops = Get<uint64_t>(counters, "queue_drops", 0);
    queue_drops_rising_ = drops > last_queue_drops_;  // blocks lost since the last STATUS
    last_queue_drops_ = drops;
  } else if (cls == "SESSION") {
    session_ = j;
  } else if (cls == "CALIBRATION") {
    calibration_ = j;
  } else if (cls == "VERSION") {
    version_ = j;
  } else if (cls == "ONLINE") {
    online_ = j;
    if (Get<bool>(j, "online", true) == false)
      SetLink(false, "the rig went offline", now_s);
  } else if (cls == "TMI") {
    AddPoint(&tmi_, now_s, Num(j, "field"), now_s);
  } else if (cls == "TENSOR") {
    AddPoint(&invariant_, now_s, RootMinusI1(Get<json>(j, "G", json())), now_s);
    const double lat = Num(j, "lat"), lon = Num(j, "lon");
    if (std::isfinite(lat) && std::isfinite(lon) && Num(j, "fix", 0) >= 2) {
      if (!frame_) frame_.emplace(lat, lon);
      const calib::Vec3 p = frame_->ToEnu(lat, lon);
      if (track_.empty() || std::hypot(p.x() - track_.back()[0],
                                       p.y() - track_.back()[1]) >= o_.track_step_m) {
        track_.push_back({p.x(), p.y()});
        if (track_.size() > o_.track_points) track_.erase(track_.begin());
      }
    }
  } else if (cls == "CONTROL" || cls == "ERROR") {
    control_ = j;  // the daemon's answer to the console's command
  } else if (cls == "TARGET") {
    if (j.contains("id") && j["id"].is_number_integer()) targets_[j["id"].get<int>()] = j;
  }
}

void RigView::SetLink(bool up, const std::string& why, double now_s) {
  link_up_ = up;
  link_why_ = why;
  Grade(now_s);
}

void RigView::SetLocalDisk(std::optional<double> used_pct, const std::string& path) {
  local_disk_pct_ = used_pct;
  local_disk_path_ = path;
}

void RigView::Tick(double now_s) { Grade(now_s); }

void RigView::Grade(double now_s) {
  std::vector<BoardItem> b;
  // The link to the rig's stream first: without it nothing else is current.
  const bool stale = !last_status_s_ || now_s - *last_status_s_ > o_.status_stale_s;
  if (!link_up_ && lines_ == 0 && link_why_ == kNotYet) {
    b.push_back({"link", "link", "warn", "connecting"});
  } else if (!link_up_) {
    b.push_back({"link", "link", "fail", "no stream: " + link_why_});
  } else if (stale) {
    b.push_back({"link", "link", last_status_s_ ? "fail" : "warn",
                 last_status_s_
                     ? "no STATUS for " + Fixed(now_s - *last_status_s_, 0) + " s"
                     : "connected, waiting for the first STATUS"});
  } else {
    b.push_back(
        {"link", "link", "ok", "STATUS " + Fixed(now_s - *last_status_s_, 1) + " s ago"});
  }
  const json& st = status_;
  const json devices = Get<json>(st, "devices", json::object());
  const json gnss = Get<json>(st, "gnss", json());
  for (const auto& [key, d] : devices.items()) {
    const std::string state = Str(d, "state");
    BoardItem item{key, "devices", GradePart(state), ""};
    item.reason = Str(d, "name") + ": " + state;
    const std::string last = Str(d, "last_error");
    if (!last.empty() && state != last) item.reason += " (last error: " + last + ")";
    if (key == "gnss" && gnss.is_object()) {
      // The receiver's device row and its fix, one row: the worse of them.
      const std::string g = Str(gnss, "state");
      const std::string grade = g == "ok"                         ? "ok"
                                : g.rfind("disconnected", 0) == 0 ? "fail"
                                                                  : "warn";
      if (Rank(grade) > Rank(item.state)) item.state = grade;
      const double age = Num(gnss, "age_s");
      item.reason += "; fix " + std::to_string(Get<int64_t>(gnss, "fix", 0)) + "-D " + g;
      if (std::isfinite(age)) item.reason += ", age " + Fixed(age, 1) + " s";
      const int sats = Get<int64_t>(gnss, "satellites", -1);
      if (sats >= 0) item.reason += ", " + std::to_string(sats) + " satellites";
    }
    b.push_back(item);
  }
  if (const json clock = Get<json>(st, "clock", json()); clock.is_object()) {
    const bool sync = Get<bool>(clock, "synchronised", false);
    b.push_back(
        {"clock", "gnss", sync ? "ok" : "warn",
         sync ? "synchronised, offset " + Fixed(Num(clock, "offset_s", 0), 6) + " s"
              : Str(clock, "warning")});
  }
  const json outputs = Get<json>(st, "outputs", json::object());
  for (const auto& [key, o] : outputs.items()) {
    const std::string state = Str(o, "state");
    const uint64_t dropped = Get<uint64_t>(o, "dropped", 0);
    std::string grade = GradePart(state);
    if (grade == "ok" && dropped > 0) grade = "warn";
    b.push_back({key, "outputs", grade,
                 state + (dropped ? ", " + std::to_string(dropped) + " dropped" : "")});
  }
  if (const json t = Get<json>(st, "targets", json()); t.is_object()) {
    const std::string state = Str(t, "state");
    b.push_back({"targets", "targets", state == "ok" ? "ok" : "warn",
                 state + ", " + std::to_string(Get<int64_t>(t, "found", 0)) + " found, " +
                     std::to_string(Get<int64_t>(t, "frames", 0)) + " frames"});
  }
  // The disk: STATUS's own member when the daemon states it, else the
  // console's reading of a folder it was given, else not known.
  std::optional<double> disk_pct;
  std::string disk_where;
  if (const json d = Get<json>(st, "disk", json()); d.is_object()) {
    const double pct = Num(d, "used_pct");
    const double free_b = Num(d, "free_bytes"), total_b = Num(d, "total_bytes");
    if (std::isfinite(pct)) {
      disk_pct = pct;
    } else if (std::isfinite(free_b) && total_b > 0) {
      disk_pct = 100 * (1 - free_b / total_b);
    }
    disk_where = Str(d, "path").empty() ? "the rig's state folder" : Str(d, "path");
  } else if (local_disk_pct_) {
    disk_pct = local_disk_pct_;
    disk_where = local_disk_path_;
  }
  if (disk_pct) {
    b.push_back({"disk", "disk",
                 *disk_pct > o_.disk_alarm_pct        ? "fail"
                 : *disk_pct > o_.disk_alarm_pct - 10 ? "warn"
                                                      : "ok",
                 Fixed(*disk_pct, 1) + " % used (" + disk_where + ")"});
  } else {
    b.push_back({"disk", "disk", "warn", "not reported by the rig (give --disk DIR)"});
  }
  // The queues: the card's blocks dropped, and the MQTT disk queue.
  bool growing = mqtt_queue_.size() > static_cast<size_t>(o_.queue_growth_statuses);
  for (size_t k = 1; growing && k < mqtt_queue_.size(); ++k)
    growing = mqtt_queue_[k] > mqtt_queue_[k - 1];
  std::string qreason = std::to_string(last_queue_drops_) + " blocks dropped";
  if (!mqtt_queue_.empty())
    qreason += ", MQTT " + std::to_string(mqtt_queue_.back()) + " lines queued" +
               (growing ? " and growing" : "");
  b.push_back({"queue", "queue",
               growing               ? "fail"
               : queue_drops_rising_ ? "warn"
                                     : "ok",
               qreason});
  board_ = std::move(b);

  // Alarms: a failing device or output, a stale fix, a full disk, a growing
  // queue, a lost link. Each stays until acknowledged.
  std::map<std::string, std::string> now;
  for (const BoardItem& i : board_) {
    if (i.group == "devices" && i.state == "fail")
      now["device:" + i.device] = i.device + " failing: " + i.reason;
    if (i.group == "outputs" && i.state == "fail")
      now["output:" + i.device] = i.device + " failing: " + i.reason;
    if (i.device == "link" && i.state == "fail") now["link"] = i.reason;
  }
  if (gnss.is_object() &&
      (Str(gnss, "state") == "stale" || Str(gnss, "state") == "no_fix") &&
      Num(gnss, "reports", 0) > 0)
    now["gnss:stale"] = "GNSS fix " + Str(gnss, "state") + ", age " +
                        Fixed(Num(gnss, "age_s", 0), 1) + " s";
  if (disk_pct && *disk_pct > o_.disk_alarm_pct)
    now["disk"] = "disk " + Fixed(*disk_pct, 1) + " % full (" + disk_where + ")";
  if (growing) now["queue"] = "MQTT queue growing: " + qreason;
  for (Alarm& a : alarms_) {
    const auto it = now.find(a.id);
    a.active = it != now.end();
    if (a.active) a.text = it->second;
  }
  std::erase_if(alarms_, [](const Alarm& a) { return a.acked && !a.active; });
  for (const auto& [id, text] : now) {
    if (std::none_of(alarms_.begin(), alarms_.end(),
                     [&](const Alarm& a) { return a.id == id; }))
      alarms_.push_back({id, text, now_s, true, false});
  }
}

void RigView::Acknowledge() {
  std::erase_if(alarms_, [](const Alarm& a) { return !a.active; });
  for (Alarm& a : alarms_) a.acked = true;
}

json RigView::ToJson() const {
  json j;
  j["rig"] = rig_;
  json board = json::array();
  std::string worst = "ok";
  for (const BoardItem& i : board_) {
    board.push_back({{"device", i.device},
                     {"group", i.group},
                     {"state", i.state},
                     {"reason", i.reason}});
    if (Rank(i.state) > Rank(worst)) worst = i.state;
  }
  j["board"] = board;
  j["state"] = worst;
  // The session: STATUS's words, the last SESSION line, the last calibration.
  json s;
  s["status"] = Str(status_, "session");
  if (session_.is_object()) {
    s["name"] = Str(session_, "name");
    s["state"] = Str(session_, "state");
    s["posture"] = Get<int64_t>(session_, "posture", 0);
    s["of"] = Get<int64_t>(session_, "of", 0);
    s["reason"] = Str(session_, "reason");
  } else {
    // Before any SESSION line: "running 3/20" in STATUS is enough for progress.
    std::smatch m;
    const std::string st = Str(status_, "session");
    if (std::regex_search(st, m, std::regex(R"((\d+)/(\d+))"))) {
      s["posture"] = std::stoi(m[1]);
      s["of"] = std::stoi(m[2]);
    }
  }
  s["calibration"] = Str(status_, "calibration");
  if (calibration_.is_object()) {
    s["verdict"] = Str(calibration_, "verdict");
    s["calibration_id"] = Str(calibration_, "id");
    s["method"] = Str(calibration_, "method");
    s["tmi_rmse_nT"] = Get<json>(calibration_, "tmi_rmse_nT", json::array());
  }
  j["session"] = s;
  json chart;
  chart["window_s"] = o_.chart_window_s;
  for (const auto& [name, series] :
       {std::pair{"tmi", &tmi_}, {"invariant", &invariant_}}) {
    json pts = json::array();
    for (const auto& p : *series) pts.push_back({std::round(p[0] * 1000) / 1000, p[1]});
    chart[name] = pts;
  }
  j["chart"] = chart;
  json track = json::array();
  for (const auto& p : track_)
    track.push_back({std::round(p[0] * 100) / 100, std::round(p[1] * 100) / 100});
  j["track"] = track;
  json targets = json::array();
  for (const auto& [id, t] : targets_) {
    json r{{"id", id},
           {"time", Str(t, "time")},
           {"depth_m", Num(t, "depth_m")},
           {"sigma_east_m", Num(t, "sigma_east_m")},
           {"sigma_north_m", Num(t, "sigma_north_m")},
           {"sigma_depth_m", Num(t, "sigma_depth_m")},
           {"snr", Num(t, "snr")},
           {"passes", Get<int64_t>(t, "passes", 1)},
           {"lat", Num(t, "lat")},
           {"lon", Num(t, "lon")}};
    if (frame_ && std::isfinite(Num(t, "lat")) && std::isfinite(Num(t, "lon"))) {
      const calib::Vec3 p = frame_->ToEnu(Num(t, "lat"), Num(t, "lon"));
      r["east_m"] = std::round(p.x() * 100) / 100;
      r["north_m"] = std::round(p.y() * 100) / 100;
    }
    for (auto& [k, v] : r.items())
      if (v.is_number_float() && !std::isfinite(v.get<double>())) v = nullptr;
    targets.push_back(r);
  }
  j["targets"] = targets;
  json alarms = json::array();
  size_t unacked = 0;
  for (const Alarm& a : alarms_) {
    alarms.push_back({{"id", a.id},
                      {"text", a.text},
                      {"since", a.since_s},
                      {"active", a.active},
                      {"acked", a.acked}});
    if (!a.acked) ++unacked;
  }
  j["alarms"] = alarms;
  j["unacked"] = unacked;
  if (control_.is_object()) j["control"] = control_;
  j["lines"] = lines_;
  j["bad_lines"] = bad_lines_;
  return j;
}

}  // namespace tensorcal::console
