// The tensor CSV of `tensorcal replay --format csv`: one row per TensorFrame,
// its columns named as the NetCDF file's variables (docs/netcdf.md), numbers to
// the TENSOR line's precision, empty cells where NetCDF has fill values.
//
//   std::string csv = TensorCsvHeader();
//   for (const TensorFrame& f : frames) AppendTensorCsvRow(f, &csv);
#pragma once

#include <string>

#include "rig/tensor_frame.h"

namespace tensorcal::rig {

// The header line, with its newline:
// time,seq,lat,lon,alt,fix,gnss_age,b_x,b_y,b_z,tmi,Bxx,…,Bzz,temperature,flags,calibration
std::string TensorCsvHeader();
// One row with its newline; time as on the TENSOR line (ISO 8601 UTC, ms),
// flags as the NetCDF variable's bits (rig::FrameFlags).
void AppendTensorCsvRow(const TensorFrame& f, std::string* out);

}  // namespace tensorcal::rig
