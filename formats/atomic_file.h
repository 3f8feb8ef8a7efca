// Writes a file all at once: temp file in the same folder, fsync, rename.
// A crash or an error leaves either the old file or the new one, never half.
#pragma once

#include <string>

#include "common/result.h"

namespace tensorcal::formats {

Status WriteFileAtomic(const std::string& path, const std::string& content);
// Reads a whole file; the error names the file.
Result<std::string> ReadFile(const std::string& path);
// stem + ext if no such file exists, else the first free stem.N + ext (N = 1, 2, …):
// the name of a rotated output, unique even when two are made in the same second.
std::string UnusedPath(const std::string& stem, const std::string& ext);

}  // namespace tensorcal::formats
