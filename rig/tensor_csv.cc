// The tensor CSV: a frame a row.
#include "rig/tensor_csv.h"

#include <cmath>
#include <cstdio>

#include "formats/stream_json.h"
#include "rig/json_writer.h"
#include "rig/netcdf_writer.h"

namespace tensorcal::rig {

namespace {

// ",v", or an empty field when v is not a number (a fix without height, no age).
void Fixed(std::string* out, double v, int decimals) {
  if (!std::isfinite(v)) {
    *out += ',';
    return;
  }
  *out += ',';
  AppendFixed(out, v, decimals);
}

}  // namespace

std::string TensorCsvHeader() {
  std::string h = "time,seq,lat,lon,alt,fix,gnss_age,b_x,b_y,b_z,tmi";
  for (const char* ij : {"xx", "xy", "xz", "yx", "yy", "yz", "zx", "zy", "zz"})
    h += std::string(",B") + ij;
  return h + ",temperature,flags,calibration\n";
}

void AppendTensorCsvRow(const TensorFrame& f, std::string* out) {
  *out += formats::IsoTime(f.utc_ns);
  *out += ',' + std::to_string(f.seq);
  if (HasFix(f)) {  // the TENSOR line's precision: 8 decimals of a degree, mm
    Fixed(out, f.position->lat_deg, 8);
    Fixed(out, f.position->lon_deg, 8);
    Fixed(out, f.position->alt_m, 3);
  } else {
    *out += ",,,";
  }
  *out += ',' + std::to_string(f.position ? f.position->fix : 0);
  if (f.position)
    Fixed(out, f.position->age_s, 3);
  else
    *out += ',';
  for (int a = 0; a < 3; ++a) Fixed(out, f.tensor.centre[a], 4);
  Fixed(out, f.tensor.tmi, 4);
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) Fixed(out, f.tensor.g(i, j), 4);
  if (f.temp_C)
    Fixed(out, *f.temp_C, 3);
  else
    *out += ',';
  *out += ',' + std::to_string(FrameFlags(f)) + ',';
  // An id is a timestamp or a path; quote it only when it needs it (RFC 4180).
  const std::string& id = f.calibration.str();
  if (id.find_first_of(",\"\n") == std::string::npos) {
    *out += id;
  } else {
    *out += '"';
    for (char c : id) *out += c == '"' ? std::string("\"\"") : std::string(1, c);
    *out += '"';
  }
  *out += '\n';
}

}  // namespace tensorcal::rig
