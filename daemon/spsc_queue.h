// A bounded single-producer single-consumer queue, lock-free: how data cross
// from an acquisition thread to the processing thread. Push never blocks; a
// full queue refuses (the caller counts the drop and marks a gap).
#pragma once

#include <atomic>
#include <cstddef>
#include <optional>
#include <vector>

namespace tensorcal::daemon {

template <typename T>
class SpscQueue {
 public:
  explicit SpscQueue(size_t capacity) : slots_(capacity + 1) {}
  // Producer thread only.
  bool Push(T&& v) {
    const size_t t = tail_.load(std::memory_order_relaxed);
    const size_t next = (t + 1) % slots_.size();
    if (next == head_.load(std::memory_order_acquire)) return false;
    slots_[t] = std::move(v);
    tail_.store(next, std::memory_order_release);
    return true;
  }
  // Consumer thread only.
  std::optional<T> Pop() {
    const size_t h = head_.load(std::memory_order_relaxed);
    if (h == tail_.load(std::memory_order_acquire)) return std::nullopt;
    T v = std::move(slots_[h]);
    head_.store((h + 1) % slots_.size(), std::memory_order_release);
    return v;
  }

 private:
  std::vector<T> slots_;
  alignas(64) std::atomic<size_t> head_{0};
  alignas(64) std::atomic<size_t> tail_{0};
};

}  // namespace tensorcal::daemon
