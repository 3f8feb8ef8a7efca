// What the console knows of one rig, built from the rig's stream lines (the TCP
// stream's, or its MQTT topics'): the STATUS board graded ok / warn / fail with
// the reason in words, the session, the strip chart's series, the track in local
// metres, the targets, and the alarms that stay until acknowledged.
//
//   RigView v("rig");
//   v.Feed(line, now_s);            // every line the rig sends, as it comes
//   v.Tick(now_s);                  // once a second: link and staleness checks
//   nlohmann::json j = v.ToJson();  // what the page draws (docs/console.md)
//
// Pure bookkeeping: no I/O, no threads; the owner serialises access.
#pragma once

#include <cstdint>
#include <deque>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "locate/local_frame.h"

namespace tensorcal::console {

struct RigViewOptions {
  double chart_window_s = 300;    // the strip chart's span
  double chart_step_s = 0.5;      // one point per series per step at most
  double track_step_m = 0.25;     // a track point once the rig moved this far
  size_t track_points = 20000;    // the oldest go beyond this
  double status_stale_s = 5;      // no STATUS this long: the link is failing
  double disk_alarm_pct = 90;     // disk use above this raises an alarm
  int queue_growth_statuses = 3;  // the MQTT queue grew this many STATUS in a row
  bool IsValid(std::string* error) const;
};

// One row of the STATUS board.
struct BoardItem {
  std::string device;  // data-device: adc, platform, tmi, gnss, clock, capture, …
  std::string group;   // "devices", "gnss", "outputs", "disk", "queue", "link", …
  std::string state;   // "ok", "warn", "fail"
  std::string reason;  // in words
};

struct Alarm {
  std::string id;      // "device:platform", "gnss:stale", "disk", "queue", "link"
  std::string text;    // what went wrong, in words
  double since_s = 0;  // when it came on (the console's clock)
  bool active = true;  // its condition still holds
  bool acked = false;
};

class RigView {
 public:
  explicit RigView(std::string rig, RigViewOptions o = {});
  // One line of the rig's stream (JSON text); a line that does not parse or has
  // no class is counted and otherwise ignored.
  void Feed(const std::string& line, double now_s);
  // The link to the rig: up (lines arrive) or down with why.
  void SetLink(bool up, const std::string& why, double now_s);
  // Re-grades the board (staleness) and updates the alarms.
  void Tick(double now_s);
  // Acknowledges every alarm: one whose condition cleared goes, one still
  // active stays, marked acknowledged, until its condition clears.
  void Acknowledge();
  // An extra disk reading when the STATUS has none (the console's own statvfs
  // of a folder it was given): percent used.
  void SetLocalDisk(std::optional<double> used_pct, const std::string& path);
  const std::vector<BoardItem>& board() const { return board_; }
  const std::vector<Alarm>& alarms() const { return alarms_; }
  nlohmann::json ToJson() const;
  const std::string& rig() const { return rig_; }
  uint64_t lines() const { return lines_; }

 private:
  void Grade(double now_s);
  void AddPoint(std::deque<std::array<double, 2>>* s, double t, double v, double now_s);

  std::string rig_;
  RigViewOptions o_;
  uint64_t lines_ = 0, bad_lines_ = 0;
  bool link_up_ = false;
  std::string link_why_ = "not connected yet";  // kNotYet: no attempt yet
  std::optional<double> last_status_s_{};
  nlohmann::json status_, session_, calibration_, version_, online_, control_;
  std::map<int, nlohmann::json> targets_;
  std::deque<std::array<double, 2>> tmi_, invariant_;  // (console time s, value)
  std::optional<locate::LocalFrame> frame_{};
  std::vector<std::array<double, 2>> track_;  // east, north m
  std::optional<double> local_disk_pct_{};
  std::string local_disk_path_;
  std::vector<uint64_t> mqtt_queue_;  // queued lines at the last STATUS lines
  uint64_t last_queue_drops_ = 0;
  bool queue_drops_rising_ = false;
  std::vector<BoardItem> board_;
  std::vector<Alarm> alarms_;
};

}  // namespace tensorcal::console
