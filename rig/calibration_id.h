// CalibrationId: the id of the calibration in force, as every TensorFrame carries
// it (the TENSOR line's "calibration", the CSV's column, NetCDF's variable).
//
//   CalibrationId id = CalibrationId::Of("2026-12-13T04:05:06Z");
//   frame.calibration = id;                 // a pointer copy: no allocation
//   line += id.str();
//
// An id is interned: Of() keeps one copy of each distinct id for the life of
// the process, and a CalibrationId points at it. Stamping a frame therefore
// costs a pointer, where a std::string copy allocated per frame for any id
// longer than 15 characters (a timestamp id is 20), and two ids are equal when
// their pointers are. The table only grows by the ids a process loads (one per
// calibration or reload), so it stays a few entries long; Of() takes a lock and
// is meant for SetCalibration, not for each frame.
#pragma once

#include <string>
#include <string_view>

namespace tensorcal::rig {

class CalibrationId {
 public:
  CalibrationId() = default;  // "": no calibration, the vectors are raw
  static CalibrationId Of(std::string_view id);
  const std::string& str() const { return s_ ? *s_ : Empty(); }
  bool empty() const { return s_ == nullptr; }
  friend bool operator==(CalibrationId a, CalibrationId b) { return a.s_ == b.s_; }

 private:
  explicit CalibrationId(const std::string* s) : s_(s) {}
  static const std::string& Empty();
  const std::string* s_ = nullptr;  // null: ""
};

}  // namespace tensorcal::rig
