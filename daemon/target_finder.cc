// TargetFinder: the live chain's thread, its queue and its STATUS.
#include "daemon/target_finder.h"

#include <spdlog/spdlog.h>

#include "daemon/status_board.h"

namespace tensorcal::daemon {

TargetFinder::TargetFinder(const Options& o, StatusBoard* board,
                           std::function<void(std::string)> publish)
    : o_(o),
      board_(board),
      publish_(std::move(publish)),
      chain_(o.chain, o.height_m, o.track) {
  report_.state = "waiting: no frames yet";
  board_->SetTargets(report_);
  thread_ = std::thread([this] { Loop(); });
}

TargetFinder::~TargetFinder() {
  {
    std::lock_guard<std::mutex> l(mu_);
    stop_ = true;
  }
  cv_.notify_one();
  if (thread_.joinable()) thread_.join();
}

void TargetFinder::Offer(std::span<const rig::TensorFrame> frames) {
  if (frames.empty()) return;
  {
    std::lock_guard<std::mutex> l(mu_);
    if (queued_frames_ + frames.size() > o_.queue_frames) {  // the chain fell behind
      report_.dropped += frames.size();
      board_->SetTargets(report_);
      return;
    }
    queued_frames_ += frames.size();
    queue_.push_back({{frames.begin(), frames.end()}, std::nullopt});
  }
  cv_.notify_one();
}

void TargetFinder::OfferFix(const drivers::gnss::Tpv& report) {
  {
    std::lock_guard<std::mutex> l(mu_);
    queue_.push_back({{}, report});
  }
  cv_.notify_one();
}

void TargetFinder::Finish() {
  {
    std::lock_guard<std::mutex> l(mu_);
    stop_ = true;  // the loop runs what is queued, then returns
  }
  cv_.notify_one();
  if (thread_.joinable()) thread_.join();
  Publish(chain_.Finish());  // the thread is gone: the chain is ours
}

void TargetFinder::Loop() {
  std::unique_lock<std::mutex> l(mu_);
  while (true) {
    cv_.wait(l, [this] { return stop_ || !queue_.empty(); });
    if (queue_.empty()) return;  // stopping, and nothing left
    Item item = std::move(queue_.front());
    queue_.pop_front();
    queued_frames_ -= item.frames.size();
    l.unlock();
    if (item.fix) {
      chain_.AddFix(*item.fix);
    } else {
      Publish(chain_.Add(item.frames));
    }
    l.lock();
  }
}

// STATUS from the chain's counters, then a TARGET line per target new or updated.
void TargetFinder::Publish(const std::vector<formats::TargetRecord>& changed) {
  const locate::LiveCounters& c = chain_.counters();
  std::vector<std::string> lines;
  {
    std::lock_guard<std::mutex> l(mu_);
    const uint64_t before = report_.found;
    report_.found = chain_.targets().size();
    report_.updates += changed.size() - (report_.found - before);
    for (const formats::TargetRecord& r : changed) {
      const locate::Target& t = r.target;
      spdlog::info("target {}: {:.7f} {:.7f}, {:.2f} m deep, {:.2f} A·m², {} pass(es)",
                   t.id, r.lat_deg, r.lon_deg, t.depth_m(), t.moment_enu.norm(),
                   t.passes);
      lines.push_back(rig::TargetLine(r, ++seq_));
    }
    const std::string& idle = chain_.idle_because();
    report_.state = idle.empty() ? "ok" : "waiting: " + idle;
    report_.frames = c.frames;
    report_.skipped = chain_.skipped();
    report_.candidates = c.candidates;
    report_.rejected = c.rejected;
    if (!c.reasons.empty()) report_.last_rejected = c.reasons.back();
    board_->SetTargets(report_);
  }
  for (std::string& line : lines) publish_(std::move(line));
}

}  // namespace tensorcal::daemon
