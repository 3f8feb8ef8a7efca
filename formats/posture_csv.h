// The posture-set CSV of SPEC §9.1: reader with file:line:column errors, writer.
#pragma once

#include <string>
#include <vector>

#include "calib/posture.h"
#include "common/result.h"

namespace tensorcal::formats {

struct PostureFile {
  calib::PostureSet postures;
  std::vector<std::string> warnings;  // e.g. unknown columns, each naming the file
};

// Parses CSV text; `name` is the file name used in messages.
Result<PostureFile> ParsePostureCsv(const std::string& text, const std::string& name);
Result<PostureFile> ReadPostureCsv(const std::string& path);

// The CSV text of a posture set: required columns, then ref_* when every posture
// has a reference, roll/pitch/yaw when every posture has angles, temp_C likewise.
std::string FormatPostureCsv(const calib::PostureSet& postures,
                             const std::string& comment = "");

}  // namespace tensorcal::formats
