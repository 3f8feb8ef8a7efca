// The bin store of store.h.
#include "locate/store.h"

#include <algorithm>
#include <cmath>

namespace tensorcal::locate::detail {

BinStore::Key BinStore::KeyOf(double x, double y) const {
  return {static_cast<int64_t>(std::floor(x / cell_m_)),
          static_cast<int64_t>(std::floor(y / cell_m_))};
}

void BinStore::PopFront(Cell& c) {
  const int segment = c.bins.front().segment;
  c.bins.pop_front();
  --size_;
  if (c.bins.empty() || c.bins.front().segment != segment) c.segments.pop_front();
}

void BinStore::Add(const FitBin& b) {
  const Key key = KeyOf(b.centre_enu.x(), b.centre_enu.y());
  Cell& c = cells_[key];
  if (c.segments.empty() || c.segments.back() != b.segment) {
    c.segments.push_back(b.segment);
    // A cell's bins are in survey order, so its oldest pass is at the front.
    if (c.segments.size() > kPassesPerCell) {
      const int oldest = c.segments.front();
      while (!c.bins.empty() && c.bins.front().segment == oldest) PopFront(c);
    }
  }
  c.bins.push_back(b);
  ++size_;
  order_.emplace_back(key, b.seq);
  while (size_ > kMaxBins) {
    const auto [k, seq] = order_.front();
    order_.pop_front();
    const auto it = cells_.find(k);
    if (it == cells_.end() || it->second.bins.empty() ||
        it->second.bins.front().seq != seq)
      continue;  // already gone with its cell's oldest pass
    PopFront(it->second);
    if (it->second.bins.empty()) cells_.erase(it);
  }
  if (order_.size() > 2 * size_ + 4096) Compact();
}

// Drops the entries of bins that went with their cell's oldest pass: a bin is
// still held if its cell's first bin is no later than it.
void BinStore::Compact() {
  std::deque<std::pair<Key, uint64_t>> kept;
  for (const auto& [k, seq] : order_) {
    const auto it = cells_.find(k);
    if (it != cells_.end() && !it->second.bins.empty() &&
        it->second.bins.front().seq <= seq)
      kept.emplace_back(k, seq);
  }
  order_ = std::move(kept);
}

// The bins are found by pointer and copied once, in order: a window of a survey
// driven over many times holds thousands of 256-byte bins.
std::vector<FitBin> BinStore::Within(const Vec3& c, double r) const {
  std::vector<const FitBin*> found;
  const Key lo = KeyOf(c.x() - r, c.y() - r), hi = KeyOf(c.x() + r, c.y() + r);
  for (int64_t x = lo.x; x <= hi.x; ++x) {
    for (int64_t y = lo.y; y <= hi.y; ++y) {
      const auto it = cells_.find({x, y});
      if (it == cells_.end()) continue;
      for (const FitBin& b : it->second.bins) {
        if (HorizontalDistance(b.centre_enu, c) <= r) found.push_back(&b);
      }
    }
  }
  std::sort(found.begin(), found.end(),
            [](const FitBin* a, const FitBin* b) { return a->seq < b->seq; });
  std::vector<FitBin> out;
  out.reserve(found.size());
  for (const FitBin* b : found) out.push_back(*b);
  return out;
}

}  // namespace tensorcal::locate::detail
