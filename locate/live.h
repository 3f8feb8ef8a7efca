// LiveLocator: the target chain over a survey as it comes, frame block by frame
// block, for the daemon (and for `tensorcal replay --targets`, which feeds it the
// same blocks, so that both find the same targets). FindTargets is this engine
// over all the frames at once, then Finish.
//
//   LiveLocator live(options);
//   for (each block of frames) {
//     for (const Target& t : live.Add(block)) publish(t);   // new, or updated
//   }
//   for (const Target& t : live.Finish()) publish(t);
//   live.targets();   // every target as it stands now, by id
//
// A candidate's final fit is done once the rig is window_m/2 past it, jointly
// with the candidates whose windows overlap its own. When a later pass (a
// neighbouring line) sees a target already reported, or crosses its window, the
// target is fitted again with every pass and comes out of Add with the same id:
// an update. The result does not depend on how the frames are cut into blocks:
// everything is decided in the order of the frames, by the frames alone.
//
// Memory: the survey's bins (256 bytes each, 5 cm of track) for the fits of
// later passes, at most the last 8 passes of any window_m/4 square and 2²⁰ bins
// in all (268 MB; a 1 h survey at 2 m/s is 144 000 bins, under 50 MB all told);
// of the current pass, what its background and detection still look at.
// Output lags the rig by window_m/2 of track, plus a bin.
//
// Threading: belongs to one thread (the daemon's targets thread).
#pragma once

#include <memory>
#include <span>
#include <string>
#include <vector>

#include "locate/locate.h"

namespace tensorcal::locate {

struct LiveCounters {
  size_t frames = 0;
  size_t skipped_no_fix = 0, skipped_no_heading = 0;
  // Candidates found so far, and fits that gave no target (nor an update).
  size_t candidates = 0, rejected = 0;
  std::vector<std::string> reasons;  // the last rejections, newest last (at most 20)
  // Bins held for the fits of later passes: the engine's memory, about 256 bytes
  // each. A cell of window_m/4 × window_m/4 keeps its last 8 passes, the whole
  // at most 2²⁰ bins (268 MB); a 1 h survey at 2 m/s in 5 cm bins is 144 000.
  size_t bins_stored = 0;
};

class LiveLocator {
 public:
  explicit LiveLocator(const Options& o);
  ~LiveLocator();
  LiveLocator(const LiveLocator&) = delete;
  LiveLocator& operator=(const LiveLocator&) = delete;

  // Frames in time order. Returns the targets whose fit these frames completed or
  // changed (new ones, and updates of earlier ones under their id).
  std::vector<Target> Add(std::span<const Frame> frames);
  // The end of the survey: every open candidate is fitted now.
  std::vector<Target> Finish();
  // Every target so far, ordered by id.
  std::vector<Target> targets() const;
  const LiveCounters& counters() const;
  // The survey as it stands: the targets, and one reason for each candidate that
  // has none (FindTargets' result once Finish has run).
  Survey Summary() const;

 private:
  struct State;
  std::unique_ptr<State> s_;
};

}  // namespace tensorcal::locate
