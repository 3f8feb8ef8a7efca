// NetcdfWriter: TensorFrames to a NetCDF-4 file following CF-1.8, discrete
// sampling geometry of one trajectory (featureType "trajectory", CF §H.4.1): the
// survey file geophysicists open (the variables: docs/netcdf.md).
//
//   NetcdfOptions o;
//   o.calibration_json = formats::FormatCalibrationJson(file);
//   o.calibration_id = file.created;
//   o.rig_json = rig.ToJson();
//   auto w = NetcdfWriter::Create("survey.nc", o);
//   if (!w) ...;
//   (*w)->Append(frames);   // buffered in columns; written a chunk at a time
//   (*w)->Flush();          // written and nc_sync'ed: readable after a crash
//   (*w)->Close();
//
// Frames are written as they are: a frame without a position has fill values for
// lat, lon and alt and fix 0; without a temperature, a fill value there.
// The common mistake: expecting frames appended since the last Flush() (or since
// the buffer last filled) to survive a crash; only Flush() makes them durable.
// Threading: one thread owns a writer (libnetcdf is not thread-safe; two writers
// on two threads at once are not either, so the daemon has one).
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "common/result.h"
#include "rig/tensor_frame.h"

namespace tensorcal::rig {

// The bits of the "flags" variable (CF flag_masks) and of the tensor CSV's.
inline constexpr uint8_t kFlagGap = 1, kFlagNoFix = 2, kFlagOutOfRange = 4,
                         kFlagStaleFix = 8;
// A frame's flags: gap before it, no horizontal fix (no position or fix < 2),
// temperature out of the calibrated range, stale fix.
uint8_t FrameFlags(const TensorFrame& f);
// The frame has a horizontal fix: lat and lon are meaningful.
inline bool HasFix(const TensorFrame& f) { return f.position && f.position->fix >= 2; }

struct NetcdfOptions {
  // The global attribute "calibration": the calibration JSON in force ("" : the
  // vectors are raw, no calibration).
  std::string calibration_json;
  // The id frames carry (TensorFrame::calibration); sizes the per-frame
  // "calibration" variable (a longer id is cut to this length).
  std::string calibration_id;
  std::string rig_json = "{}";           // the global attribute "rig"
  std::string config;                    // the global attribute "config" ("" : none)
  std::string trajectory = "tensorcal";  // the trajectory's id (cf_role)
  std::string source = "tensorcal";      // the global attribute "source"
  // The scalar variable "height_m": the sensors above the ground; unset, it is
  // rig_json's height_m, and a rig without one gives the file none.
  std::optional<double> height_m;
  // Frames buffered per write and per HDF5 chunk along obs: larger is faster,
  // smaller loses less memory to the buffer.
  size_t chunk_frames = 16384;
  bool IsValid(std::string* error) const;
};

class NetcdfWriter {
 public:
  // Creates (or replaces) path and defines every variable and attribute.
  static Result<std::unique_ptr<NetcdfWriter>> Create(const std::string& path,
                                                      NetcdfOptions o);
  ~NetcdfWriter();  // closes; an error is logged nowhere: call Close() to see it
  NetcdfWriter(const NetcdfWriter&) = delete;
  NetcdfWriter& operator=(const NetcdfWriter&) = delete;

  // Buffers the frames; writes a chunk whenever chunk_frames are buffered.
  Status Append(std::span<const TensorFrame> frames);
  // Writes what is buffered and syncs the file (nc_sync): durable from here.
  Status Flush();
  // Flush() and close; further calls do nothing.
  Status Close();
  const std::string& path() const { return path_; }
  uint64_t frames() const { return written_ + buffered(); }
  // Bytes of data appended so far (the file is about this plus a few kB).
  uint64_t bytes() const { return frames() * bytes_per_frame_; }

 private:
  struct Columns;
  NetcdfWriter(std::string path, NetcdfOptions o, int ncid);
  Status Define();
  Status DefineStrings(int obs, int cal_dim, int traj_dim);
  Status WriteBuffered();
  size_t buffered() const;
  Status Check(int rc, const char* what) const;

  std::string path_;
  NetcdfOptions o_;
  int ncid_ = -1;  // -1: closed
  size_t cal_len_ = 1;
  std::unique_ptr<Columns> cols_;
  uint64_t written_ = 0;
  uint64_t bytes_per_frame_ = 0;
};

}  // namespace tensorcal::rig
