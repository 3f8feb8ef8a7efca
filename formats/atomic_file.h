// Writes a file all at once: temp file in the same folder, fsync, rename.
// A crash or an error leaves either the old file or the new one, never half.
#pragma once

#include <string>
#include <string_view>

#include "common/result.h"

namespace tensorcal::formats {

Status WriteFileAtomic(const std::string& path, const std::string& content);

// The same, for a file too large to hold in memory whole: Write() appends to a
// temporary file beside `path`, Commit() fsyncs it and renames it over `path`.
// Destroyed without a Commit() (an error, an exception), the temporary file is
// removed, so `path` is either the old file or the whole new one. A path that is
// a terminal, pipe or device is written as it goes.
class AtomicFile {
 public:
  static Result<AtomicFile> Create(const std::string& path);
  AtomicFile(AtomicFile&& o) noexcept;
  AtomicFile& operator=(AtomicFile&&) = delete;
  ~AtomicFile();
  Status Write(std::string_view bytes);
  Status Commit();  // further Write() and Commit() calls fail

 private:
  AtomicFile(std::string path, std::string target, std::string tmp, int fd)
      : path_(std::move(path)),
        target_(std::move(target)),
        tmp_(std::move(tmp)),
        fd_(fd) {}
  std::string path_, target_, tmp_;  // tmp_ empty: written in place (no rename)
  int fd_ = -1;
};
// Reads a whole file; the error names the file.
Result<std::string> ReadFile(const std::string& path);
// stem + ext if no such file exists, else the first free stem.N + ext (N = 1, 2, …):
// the name of a rotated output, unique even when two are made in the same second.
std::string UnusedPath(const std::string& stem, const std::string& ext);

}  // namespace tensorcal::formats
