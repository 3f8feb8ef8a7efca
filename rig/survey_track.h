// SurveyTrack: what a map needs of a NetCDF survey file (docs/netcdf.md): the
// positions of the frames with a fix and the tensor's invariant there. Reads any
// file NetcdfWriter writes (replay's or the daemon's).
//
//   auto t = ReadSurveyTrack("survey.nc");
//   if (!t) ...;                      // the message names the file and variable
//   for (size_t k = 0; k < t->lat.size(); ++k) plot(t->lon[k], t->lat[k],
//   t->invariant[k]);
#pragma once

#include <array>
#include <memory>
#include <string>
#include <vector>

#include "common/result.h"

namespace tensorcal::rig {

struct SurveyTrack {
  // Frames with a horizontal fix only (fix ≥ 2, lat and lon not fill values).
  std::vector<double> lat, lon;
  // √(−I1) of the gradient tensor, nT/m: I1 = BxxByy + ByyBzz + BxxBzz − Bxy² −
  // Byz² − Bxz² (Pedersen and Rasmussen), the rotation-invariant strength of
  // the gradient; for a symmetric trace-free tensor it is ‖G‖_F/√2.
  std::vector<double> invariant;
  size_t frames = 0;  // in the file, with a fix or not
};

Result<SurveyTrack> ReadSurveyTrack(const std::string& path);

// What the target chain (locate/) needs of a survey file: every frame's time,
// position, attitude and the four sensors' vectors, with the rig's height and
// the calibration in force. NaN where a frame has no fix or no heading.
struct SurveyFrames {
  std::vector<double> time_s;  // seconds since 1970 (UTC)
  std::vector<double> lat, lon, heading_deg, roll_deg, pitch_deg;
  std::array<std::vector<double>, 12> b;  // b1_x … b4_z, nT, platform frame
  double height_m = 0;
  std::string calibration_json;  // "" : the vectors are raw
  std::string calibration_id;
  std::string rig_json;
};
// An error names the file and what is missing: a file written before the
// attitude and sensor vectors were added, one with no height_m, or no
// calibration (targets from raw vectors would be the sensors' errors).
Result<SurveyFrames> ReadSurveyFrames(const std::string& path);

// The same file a block of frames at a time, so that a reader need not hold a
// day in memory (a 1 h survey at 1 kHz is 520 MB of columns). Open checks what
// ReadSurveyFrames checks, with the same messages; Read fills the columns of
// the next frames, each error naming the file and the variable.
//
//   auto r = SurveyFrameReader::Open("survey.nc");
//   if (!r) ...;
//   SurveyFrames block;
//   for (;;) {
//     auto n = (*r)->Read(65536, &block);
//     if (!n) ...;
//     if (*n == 0) break;
//     use(block);                          // block.time_s.size() == *n
//   }
class SurveyFrameReader {
 public:
  static Result<std::unique_ptr<SurveyFrameReader>> Open(const std::string& path);
  ~SurveyFrameReader();
  SurveyFrameReader(const SurveyFrameReader&) = delete;
  SurveyFrameReader& operator=(const SurveyFrameReader&) = delete;

  // height_m, the calibration and the rig; its columns are empty.
  const SurveyFrames& header() const { return header_; }
  size_t frames() const { return frames_; }  // in the file
  // The next at most `max` frames into out's columns (replacing what they held;
  // out's other members are left alone): how many, 0 at the end of the file.
  Result<size_t> Read(size_t max, SurveyFrames* out);

  struct Column {
    std::string name;
    int id = -1;
    double fill = 0;  // read as NaN
  };

 private:
  SurveyFrameReader() = default;
  Status OpenColumns();

  std::string path_;
  int nc_ = -1;
  size_t frames_ = 0, next_ = 0;
  SurveyFrames header_;
  std::vector<Column> columns_;  // time, lat, lon, heading, roll, pitch, b1_x … b4_z
};

// √(−I1) of a tensor given row first (g[3*i+j] = dBi/dj).
double TensorInvariant(const double* g);

}  // namespace tensorcal::rig
