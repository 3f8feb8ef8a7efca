// The posture-set CSV (docs/formats.md#posture-csv): reader with file:line:column errors,
// writer.
#pragma once

#include <string>
#include <string_view>
#include <vector>

#include "calib/posture.h"
#include "common/result.h"

namespace tensorcal::formats {

struct PostureFile {
  calib::PostureSet postures;
  std::vector<std::string> warnings;  // e.g. unknown columns, each naming the file
};

// Parses CSV text; `name` is the file name used in messages. Reads what
// spreadsheets and pandas write (formats/csv.h): a UTF-8 BOM, quoted fields, CRLF,
// and ';' or tab as the separator, found from the header. A number written with a
// decimal comma is refused with a message that says so.
Result<PostureFile> ParsePostureCsv(std::string_view text, const std::string& name);
Result<PostureFile> ReadPostureCsv(const std::string& path);

// The CSV text of a posture set: required columns, then ref_* when every posture
// has a reference, roll/pitch/yaw when every posture has angles, temp_C likewise,
// s1_temp_C … s4_temp_C when every posture has per-head temperatures.
std::string FormatPostureCsv(const calib::PostureSet& postures,
                             const std::string& comment = "");

// Several posture sets fitted together (`tensorcal calibrate` with
// several --postures files, a session with [calibration] combine): posture ids
// of set f (0-based) become (f+1)·kPostureIdStride + id, so that an outlier list
// names the set (2000017: set 2, posture 17).
inline constexpr int kPostureIdStride = 1000000;
// Appends `from`, set f of several, to *into with its ids so renumbered; an id
// outside 0..999999 is an error naming `name`.
Status JoinPostures(calib::PostureSet from, size_t f, const std::string& name,
                    calib::PostureSet* into);

}  // namespace tensorcal::formats
