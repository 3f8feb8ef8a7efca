// TargetFinder: the live target chain (rig::TargetChain, docs/targets.md) in its
// own thread, so that it can never slow acquisition. The processing thread
// offers each block's frames (a copy, into a bounded queue); the thread runs
// them through the chain and hands each target found, or updated by a later
// pass, to `publish` as a TARGET line. STATUS's `targets` says what it does,
// and why it finds nothing when the frames can give no target.
//
//   TargetFinder f(options, &board, [&](std::string line) { mailbox.Post(…); });
//   f.OfferFix(tpv);   // processing thread, each receiver report; never blocks
//   f.Offer(frames);   // processing thread, once per block; never blocks
//   f.Finish();        // at the end: every open candidate fitted and published
#pragma once

#include <condition_variable>
#include <deque>
#include <functional>
#include <mutex>
#include <optional>
#include <span>
#include <string>
#include <thread>
#include <vector>

#include "rig/lines.h"
#include "rig/target_chain.h"

namespace tensorcal::daemon {

class StatusBoard;

class TargetFinder {
 public:
  struct Options {
    locate::Options chain;  // with the rig's baseline and the calibration's noise
    double height_m = 0.4;
    rig::PositionTrackOptions track;  // the processing path's: stale_s, heading offset
    size_t queue_frames = 1 << 14;    // held for the thread; beyond, frames are dropped
  };
  TargetFinder(const Options& o, StatusBoard* board,
               std::function<void(std::string)> publish);
  ~TargetFinder();
  TargetFinder(const TargetFinder&) = delete;
  TargetFinder& operator=(const TargetFinder&) = delete;

  // Processing thread: a block's frames (copied). Never blocks.
  void Offer(std::span<const rig::TensorFrame> frames);
  // Processing thread: a receiver's report, in order with the blocks (the chain
  // places the frames between the reports on either side). Never blocks.
  void OfferFix(const drivers::gnss::Tpv& report);
  // The end of the survey: every block offered is run, then every open
  // candidate fitted and published. No Offer after it.
  void Finish();

 private:
  void Loop();
  void Publish(const std::vector<formats::TargetRecord>& changed);

  Options o_;
  StatusBoard* board_;
  std::function<void(std::string)> publish_;
  rig::TargetChain chain_;  // the thread's (Finish's once it is gone)
  std::mutex mu_;
  std::condition_variable cv_;
  struct Item {  // a block's frames, or a report
    std::vector<rig::TensorFrame> frames;
    std::optional<drivers::gnss::Tpv> fix;
  };
  std::deque<Item> queue_;
  size_t queued_frames_ = 0;
  bool stop_ = false;
  rig::TargetsReport report_;  // under mu_
  uint64_t seq_ = 0;           // TARGET lines sent
  std::thread thread_;         // last: started when the rest is built
};

}  // namespace tensorcal::daemon
