// TargetChain: the processing path's frames through the target chain
// (locate/, docs/targets.md), block by block. Frames that can give a target (a
// calibration in force, a fix, a heading) go in the local east-north-up frame
// of the survey's first usable fix; targets come back onto the earth, kept by
// id. The daemon's live finder runs it in its own thread and `tensorcal replay
// --targets` runs it inline: one piece of code, so the two cannot disagree.
//
// Given the receiver's reports (AddFix, in the order the processing path saw
// them), the chain places each frame itself, between the fixes on either side
// of it: it holds a frame until the next report is in (at most one report
// interval, or stale_s when the receiver falls silent). A live frame's own
// position came before that report and holds the last fix: a step at each
// report, and through a turn the last course, its heading most of all.
// Without reports the frames' own positions are taken.
//
//   TargetChain chain(options, cfg.height_m, track_options);
//   chain.AddFix(tpv);                                  // each report, in order
//   for (block of frames) for (const auto& r : chain.Add(block)) publish(r);
//   for (const auto& r : chain.Finish()) publish(r);   // the survey's end
//   chain.targets();                                    // all of them, by id
#pragma once

#include <deque>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "formats/targets_file.h"
#include "locate/live.h"
#include "locate/local_frame.h"
#include "rig/position_track.h"
#include "rig/tensor_frame.h"

namespace tensorcal::rig {

class TargetChain {
 public:
  TargetChain(const locate::Options& o, double height_m,
              const PositionTrackOptions& track = {});
  // A receiver's report, before the frames of the blocks processed after it.
  void AddFix(const drivers::gnss::Tpv& report);
  // Returns the targets these frames (or those they released) completed or
  // changed (an update keeps its id).
  std::vector<formats::TargetRecord> Add(std::span<const TensorFrame> frames);
  // Every frame held placed, and every open candidate fitted now. No Add after.
  std::vector<formats::TargetRecord> Finish();
  const std::vector<formats::TargetRecord>& targets() const { return found_; }
  const locate::LiveCounters& counters() const { return live_.counters(); }
  uint64_t skipped() const { return skipped_; }  // frames that could give no target
  // Why the last block's frames gave the chain nothing ("" : they did not).
  const std::string& idle_because() const { return idle_; }
  bool started() const { return origin_.has_value(); }

 private:
  // False when the frame can give no target, with why: raw vectors would locate
  // the sensors' own errors; without a fix or heading no place.
  bool Take(int64_t utc_ns, const CalibrationId& calibration,
            const std::optional<FramePosition>& position, const calib::PostureVectors& b,
            locate::Frame* out, const char** why);
  // With reports: the frames held whose next report is in (all: `all`), placed
  // by the chain's own track, into taken_.
  void Release(bool all, const char** why);
  std::vector<formats::TargetRecord> Keep(const std::vector<locate::Target>& out);

  // A frame held for the report after it: what the chain needs of it.
  struct Held {
    int64_t utc_ns;
    CalibrationId calibration;
    calib::PostureVectors b;
  };

  double height_m_;
  locate::LiveLocator live_;
  std::optional<locate::LocalFrame> origin_;
  PositionTrack track_;
  bool reports_ = false;  // AddFix was called: the chain places the frames
  std::deque<Held> held_;
  std::vector<locate::Frame> taken_;  // reused
  std::vector<formats::TargetRecord> found_;
  std::string calibration_, idle_ = "no frames yet";
  uint64_t skipped_ = 0;
};

}  // namespace tensorcal::rig
