// The daemon's stream (SPEC §9.3): newline-delimited JSON, one object a line with
// a `class` member, as gpsd does. Shared by the daemon and `tensorcal replay`.
#pragma once

#include <cstdint>
#include <string>

#include "calib/tensor.h"

namespace tensorcal::formats {

// ISO 8601 UTC with milliseconds, from nanoseconds since the epoch.
std::string IsoTime(int64_t utc_ns);

struct TensorLine {
  int64_t utc_ns = 0;
  double t = 0;  // seconds since the stream's first frame (monotonic)
  uint64_t seq = 0;
  calib::Tensor tensor;
  std::string calibration;
  bool gap = false;
  std::string gap_reason;
};
// {"class":"TENSOR","time":…,"t":…,"seq":…,"b":[…],"tmi":…,"G":[[…]…],
//  "Bxx":…,"Bxy":…,"Bxz":…,"Byx":…,"Byy":…,"Byz":…,"calibration":…[,"gap":…]}
std::string FormatTensorLine(const TensorLine& l);

}  // namespace tensorcal::formats
