// The table of interned calibration ids.
#include "rig/calibration_id.h"

#include <mutex>
#include <set>

namespace tensorcal::rig {
namespace {

// Node-based, so an entry's address never changes; never shrinks.
std::set<std::string, std::less<>>& Table() {
  static std::set<std::string, std::less<>> table;
  return table;
}

std::mutex& TableMutex() {
  static std::mutex mu;
  return mu;
}

}  // namespace

const std::string& CalibrationId::Empty() {
  static const std::string empty;
  return empty;
}

CalibrationId CalibrationId::Of(std::string_view id) {
  if (id.empty()) return CalibrationId();
  std::lock_guard<std::mutex> l(TableMutex());
  auto it = Table().find(id);
  if (it == Table().end()) it = Table().emplace(id).first;
  return CalibrationId(&*it);
}

}  // namespace tensorcal::rig
