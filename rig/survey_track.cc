// SurveyTrack: positions and the tensor invariant from a NetCDF survey file.
#include "rig/survey_track.h"

#include <netcdf.h>

#include <algorithm>
#include <cmath>

namespace tensorcal::rig {

namespace {

using Column = SurveyFrameReader::Column;

// A double-or-float variable along obs, and the value that marks a frame without.
Result<Column> LookUp(int nc, const std::string& path, const char* name) {
  Column c{name};
  if (int rc = nc_inq_varid(nc, name, &c.id); rc != NC_NOERR)
    return Error(path + ": no variable '" + name + "' (" + nc_strerror(rc) +
                 "): not a tensorcal survey file");
  c.fill = NC_FILL_DOUBLE;
  int no_fill = 0;
  nc_type t = NC_DOUBLE;
  nc_inq_vartype(nc, c.id, &t);
  if (t == NC_FLOAT) c.fill = NC_FILL_FLOAT;
  if (nc_inq_var_fill(nc, c.id, &no_fill, nullptr) == NC_NOERR && !no_fill) {
    if (t == NC_FLOAT) {
      float f = NC_FILL_FLOAT;
      if (nc_get_att_float(nc, c.id, "_FillValue", &f) == NC_NOERR) c.fill = f;
    } else {
      nc_get_att_double(nc, c.id, "_FillValue", &c.fill);
    }
  }
  return c;
}

// Frames [start, start + n) of a column, as doubles; fill values NaN.
Status ReadRange(int nc, const std::string& path, const Column& c, size_t start, size_t n,
                 std::vector<double>* out) {
  out->resize(n);
  if (n == 0) return Status::Ok();
  if (int rc = nc_get_vara_double(nc, c.id, &start, &n, out->data()); rc != NC_NOERR)
    return Error(path + ": " + c.name + ": " + nc_strerror(rc));
  for (double& v : *out)
    if (v == c.fill) v = NAN;
  return Status::Ok();
}

// The whole of a column.
Status ReadColumn(int nc, const std::string& path, const char* name, size_t n,
                  std::vector<double>* out) {
  auto c = LookUp(nc, path, name);
  if (!c) return Error(c.error());
  return ReadRange(nc, path, *c, 0, n, out);
}

}  // namespace

double TensorInvariant(const double* g) {
  const double i1 =
      g[0] * g[4] + g[4] * g[8] + g[0] * g[8] - g[1] * g[3] - g[5] * g[7] - g[2] * g[6];
  return std::sqrt(std::max(0.0, -i1));
}

Result<SurveyTrack> ReadSurveyTrack(const std::string& path) {
  int nc = -1;
  if (int rc = nc_open(path.c_str(), NC_NOWRITE, &nc); rc != NC_NOERR)
    return Error(path + ": cannot open as NetCDF: " + nc_strerror(rc));
  SurveyTrack t;
  int obs = -1;
  Status s = Status::Ok();
  if (int rc = nc_inq_dimid(nc, "obs", &obs); rc != NC_NOERR) {
    s = Error(path + ": no 'obs' dimension: not a tensorcal survey file");
  } else {
    nc_inq_dimlen(nc, obs, &t.frames);
  }
  std::vector<double> lat, lon;
  std::vector<std::vector<double>> g(9);
  if (s) s = ReadColumn(nc, path, "lat", t.frames, &lat);
  if (s) s = ReadColumn(nc, path, "lon", t.frames, &lon);
  const char* names[] = {"Bxx", "Bxy", "Bxz", "Byx", "Byy", "Byz", "Bzx", "Bzy", "Bzz"};
  for (int c = 0; c < 9 && s; ++c) s = ReadColumn(nc, path, names[c], t.frames, &g[c]);
  nc_close(nc);
  if (!s) return Error(s.error());
  for (size_t k = 0; k < t.frames; ++k) {
    if (std::isnan(lat[k]) || std::isnan(lon[k])) continue;
    double m[9];
    for (int c = 0; c < 9; ++c) m[c] = g[c][k];
    t.lat.push_back(lat[k]);
    t.lon.push_back(lon[k]);
    t.invariant.push_back(TensorInvariant(m));
  }
  return t;
}

namespace {

std::string TextAttribute(int nc, const char* name) {
  size_t len = 0;
  if (nc_inq_attlen(nc, NC_GLOBAL, name, &len) != NC_NOERR) return "";
  std::string v(len, '\0');
  if (nc_get_att_text(nc, NC_GLOBAL, name, v.data()) != NC_NOERR) return "";
  return v;
}

// The frame variables, in SurveyFrameReader's order.
std::vector<std::string> FrameVariables() {
  std::vector<std::string> v = {"time",        "lat",      "lon",
                                "heading_deg", "roll_deg", "pitch_deg"};
  for (int k = 0; k < 12; ++k)
    v.push_back("b" + std::to_string(k / 3 + 1) + "_" + std::string(1, "xyz"[k % 3]));
  return v;
}

}  // namespace

Result<std::unique_ptr<SurveyFrameReader>> SurveyFrameReader::Open(
    const std::string& path) {
  std::unique_ptr<SurveyFrameReader> r(new SurveyFrameReader);
  r->path_ = path;
  if (int rc = nc_open(path.c_str(), NC_NOWRITE, &r->nc_); rc != NC_NOERR) {
    r->nc_ = -1;
    return Error(path + ": cannot open as NetCDF: " + nc_strerror(rc));
  }
  int obs = -1, height = -1;
  if (nc_inq_dimid(r->nc_, "obs", &obs) != NC_NOERR ||
      nc_inq_dimlen(r->nc_, obs, &r->frames_) != NC_NOERR)
    return Error(path + ": no 'obs' dimension: not a tensorcal survey file");
  if (nc_inq_varid(r->nc_, "height_m", &height) != NC_NOERR ||
      nc_get_var_double(r->nc_, height, &r->header_.height_m) != NC_NOERR)
    return Error(path +
                 ": no variable 'height_m' (the sensors' height above the ground): "
                 "written before target location, or from a capture without it");
  if (Status s = r->OpenColumns(); !s) return Error(s.error());
  r->header_.calibration_json = TextAttribute(r->nc_, "calibration");
  r->header_.calibration_id = TextAttribute(r->nc_, "calibration_id");
  r->header_.rig_json = TextAttribute(r->nc_, "rig");
  if (r->header_.calibration_json.empty())
    return Error(path +
                 ": attribute 'calibration' is empty: the vectors are raw; "
                 "replay the capture with --calibration");
  return r;
}

Status SurveyFrameReader::OpenColumns() {
  for (const std::string& name : FrameVariables()) {
    auto c = LookUp(nc_, path_, name.c_str());
    if (!c && (name == "heading_deg" || name == "b1_x"))
      return Error(c.error() +
                   " (written before target location: replay its capture "
                   "again to make one with the attitude and sensor vectors)");
    if (!c) return Error(c.error());
    // Each chunk is read once, in order: without a cache HDF5 reads it straight
    // into the block, and a day's file does not fill 16 MB of cache a variable.
    nc_set_var_chunk_cache(nc_, c->id, 0, 0, 0.0f);  // a classic file has none
    columns_.push_back(*c);
  }
  return Status::Ok();
}

SurveyFrameReader::~SurveyFrameReader() {
  if (nc_ >= 0) nc_close(nc_);
}

Result<size_t> SurveyFrameReader::Read(size_t max, SurveyFrames* out) {
  const size_t n = std::min(max, frames_ - next_);
  std::vector<double>* dst[18] = {&out->time_s,      &out->lat,      &out->lon,
                                  &out->heading_deg, &out->roll_deg, &out->pitch_deg};
  for (int k = 0; k < 12; ++k) dst[6 + k] = &out->b[k];
  for (size_t k = 0; k < columns_.size(); ++k) {
    if (Status s = ReadRange(nc_, path_, columns_[k], next_, n, dst[k]); !s)
      return Error(s.error());
  }
  next_ += n;
  return n;
}

Result<SurveyFrames> ReadSurveyFrames(const std::string& path) {
  auto r = SurveyFrameReader::Open(path);
  if (!r) return Error(r.error());
  SurveyFrames f = (*r)->header();
  if (auto n = (*r)->Read((*r)->frames(), &f); !n) return Error(n.error());
  return f;
}

}  // namespace tensorcal::rig
