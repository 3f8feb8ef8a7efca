// The live engine's memory of the survey (not part of the API, store.cc): every
// kept bin, by 5 m × 5 m cell (window_m/4), for the fits of the targets near it
// when a later pass comes by.
//
// Bounded two ways: a cell keeps the bins of its last kPassesPerCell passes (a
// spot driven over again and again costs no more), and the store as a whole at
// most kMaxBins, the oldest going first. A bin is 256 bytes: a 1 h survey at
// 2 m/s in 5 cm bins is 144 000 bins, 37 MB; the cap, 1 048 576 bins, is 268 MB.
#pragma once

#include <cstdint>
#include <deque>
#include <unordered_map>
#include <vector>

#include "locate/internal.h"

namespace tensorcal::locate::detail {

class BinStore {
 public:
  static constexpr size_t kPassesPerCell = 8;
  static constexpr size_t kMaxBins = size_t{1} << 20;

  explicit BinStore(double cell_m) : cell_m_(cell_m) {}
  // Bins in survey order (seq increasing).
  void Add(const FitBin& b);
  // The bins within r of c horizontally, in survey order.
  std::vector<FitBin> Within(const Vec3& c, double r) const;
  size_t size() const { return size_; }

 private:
  struct Key {
    int64_t x, y;
    bool operator==(const Key& k) const { return x == k.x && y == k.y; }
  };
  struct Hash {
    size_t operator()(const Key& k) const {
      return std::hash<int64_t>()(k.x * 73856093 ^ k.y * 19349663);
    }
  };
  struct Cell {
    std::deque<FitBin> bins;
    std::deque<int> segments;  // the passes it holds, oldest first
  };
  Key KeyOf(double x, double y) const;
  void PopFront(Cell& c);
  void Compact();

  double cell_m_;
  std::unordered_map<Key, Cell, Hash> cells_;
  std::deque<std::pair<Key, uint64_t>> order_;  // each bin's cell, oldest first
  size_t size_ = 0;
};

}  // namespace tensorcal::locate::detail
