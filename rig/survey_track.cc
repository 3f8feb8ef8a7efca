// SurveyTrack: positions and the tensor invariant from a NetCDF survey file.
#include "rig/survey_track.h"

#include <netcdf.h>

#include <cmath>

namespace tensorcal::rig {

namespace {

// The whole of a double-or-float variable along obs, as doubles; fill values NaN.
Status ReadColumn(int nc, const std::string& path, const char* name, size_t n,
                  std::vector<double>* out) {
  int id = -1;
  if (int rc = nc_inq_varid(nc, name, &id); rc != NC_NOERR)
    return Error(path + ": no variable '" + name + "' (" + nc_strerror(rc) +
                 "): not a tensorcal survey file");
  out->assign(n, 0);
  const size_t start = 0;
  if (int rc = nc_get_vara_double(nc, id, &start, &n, out->data()); rc != NC_NOERR)
    return Error(path + ": " + name + ": " + nc_strerror(rc));
  double fill = NC_FILL_DOUBLE;
  int no_fill = 0;
  nc_type t = NC_DOUBLE;
  nc_inq_vartype(nc, id, &t);
  if (t == NC_FLOAT) fill = NC_FILL_FLOAT;
  if (nc_inq_var_fill(nc, id, &no_fill, nullptr) == NC_NOERR && !no_fill) {
    if (t == NC_FLOAT) {
      float f = NC_FILL_FLOAT;
      if (nc_get_att_float(nc, id, "_FillValue", &f) == NC_NOERR) fill = f;
    } else {
      nc_get_att_double(nc, id, "_FillValue", &fill);
    }
  }
  for (double& v : *out)
    if (v == fill) v = NAN;
  return Status::Ok();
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

Status ReadFrameColumns(int nc, const std::string& path, size_t n, SurveyFrames* f) {
  Status s = ReadColumn(nc, path, "time", n, &f->time_s);
  if (s) s = ReadColumn(nc, path, "lat", n, &f->lat);
  if (s) s = ReadColumn(nc, path, "lon", n, &f->lon);
  if (s) s = ReadColumn(nc, path, "heading_deg", n, &f->heading_deg);
  if (s) s = ReadColumn(nc, path, "roll_deg", n, &f->roll_deg);
  if (s) s = ReadColumn(nc, path, "pitch_deg", n, &f->pitch_deg);
  for (int k = 0; k < 12 && s; ++k) {
    const std::string name =
        "b" + std::to_string(k / 3 + 1) + "_" + std::string(1, "xyz"[k % 3]);
    s = ReadColumn(nc, path, name.c_str(), n, &f->b[k]);
  }
  return s;
}

}  // namespace

Result<SurveyFrames> ReadSurveyFrames(const std::string& path) {
  int nc = -1;
  if (int rc = nc_open(path.c_str(), NC_NOWRITE, &nc); rc != NC_NOERR)
    return Error(path + ": cannot open as NetCDF: " + nc_strerror(rc));
  SurveyFrames f;
  size_t n = 0;
  int obs = -1, height = -1;
  Status s = Status::Ok();
  if (nc_inq_dimid(nc, "obs", &obs) != NC_NOERR ||
      nc_inq_dimlen(nc, obs, &n) != NC_NOERR) {
    s = Error(path + ": no 'obs' dimension: not a tensorcal survey file");
  } else if (nc_inq_varid(nc, "height_m", &height) != NC_NOERR ||
             nc_get_var_double(nc, height, &f.height_m) != NC_NOERR) {
    s = Error(path +
              ": no variable 'height_m' (the sensors' height above the ground): "
              "written before target location, or from a capture without it");
  } else {
    s = ReadFrameColumns(nc, path, n, &f);
  }
  f.calibration_json = TextAttribute(nc, "calibration");
  f.calibration_id = TextAttribute(nc, "calibration_id");
  f.rig_json = TextAttribute(nc, "rig");
  nc_close(nc);
  if (!s) {
    if (s.error().find("no variable 'heading_deg'") != std::string::npos ||
        s.error().find("no variable 'b1_x'") != std::string::npos)
      return Error(s.error() +
                   " (written before target location: replay its capture "
                   "again to make one with the attitude and sensor vectors)");
    return Error(s.error());
  }
  if (f.calibration_json.empty())
    return Error(path +
                 ": attribute 'calibration' is empty: the vectors are raw; "
                 "replay the capture with --calibration");
  return f;
}

}  // namespace tensorcal::rig
