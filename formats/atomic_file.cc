// Writes a file all at once: temp file in the same folder, fsync, rename.
#include "formats/atomic_file.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <utility>

namespace tensorcal::formats {

namespace {

Status WriteAll(int fd, const std::string& path, std::string_view content) {
  const char* p = content.data();
  size_t left = content.size();
  while (left > 0) {
    const ssize_t n = write(fd, p, left);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return Error(path + ": write failed: " + std::strerror(errno));
    p += n;
    left -= static_cast<size_t>(n);
  }
  return Status::Ok();
}

}  // namespace

Result<AtomicFile> AtomicFile::Create(const std::string& path) {
  std::error_code ec;
  const auto st = std::filesystem::status(path, ec);
  if (!ec && std::filesystem::exists(st) && !std::filesystem::is_regular_file(st)) {
    // A terminal, pipe or device (e.g. /dev/stdout): no rename, just write.
    const int fd = open(path.c_str(), O_WRONLY | O_TRUNC | O_CLOEXEC);
    if (fd < 0) return Error(path + ": cannot open: " + std::strerror(errno));
    return AtomicFile(path, path, "", fd);
  }
  // Replace what a symlink points at, not the link.
  const std::filesystem::path target =
      std::filesystem::is_symlink(std::filesystem::symlink_status(path, ec))
          ? std::filesystem::canonical(path, ec)
          : std::filesystem::path(path);
  const std::filesystem::path dir =
      target.has_parent_path() ? target.parent_path() : std::filesystem::path(".");
  std::string tmpl = (dir / ("." + target.filename().string() + ".XXXXXX")).string();
  const int fd = mkstemp(tmpl.data());
  if (fd < 0) {
    return Error(path + ": cannot create a temporary file in " + dir.string() + ": " +
                 std::strerror(errno));
  }
  return AtomicFile(path, target.string(), tmpl, fd);
}

AtomicFile::AtomicFile(AtomicFile&& o) noexcept
    : path_(std::move(o.path_)),
      target_(std::move(o.target_)),
      tmp_(std::move(o.tmp_)),
      fd_(std::exchange(o.fd_, -1)) {}

AtomicFile::~AtomicFile() {
  if (fd_ < 0) return;
  close(fd_);
  if (!tmp_.empty()) unlink(tmp_.c_str());
}

Status AtomicFile::Write(std::string_view bytes) {
  if (fd_ < 0) return Error(path_ + ": the file is closed");
  return WriteAll(fd_, path_, bytes);
}

Status AtomicFile::Commit() {
  if (fd_ < 0) return Error(path_ + ": the file is closed");
  const int fd = std::exchange(fd_, -1);
  if (tmp_.empty()) {
    close(fd);
    return Status::Ok();
  }
  fchmod(fd, 0644);
  if (fsync(fd) != 0 || close(fd) != 0) {
    const std::string why = std::strerror(errno);
    unlink(tmp_.c_str());
    return Error(path_ + ": cannot flush to disk: " + why);
  }
  if (rename(tmp_.c_str(), target_.c_str()) != 0) {
    const std::string why = std::strerror(errno);
    unlink(tmp_.c_str());
    return Error(path_ + ": cannot replace the file: " + why);
  }
  // Make the rename itself durable.
  const std::filesystem::path dir = std::filesystem::path(target_).parent_path();
  const int dfd = open(dir.empty() ? "." : dir.c_str(), O_RDONLY | O_DIRECTORY);
  if (dfd >= 0) {
    fsync(dfd);
    close(dfd);
  }
  return Status::Ok();
}

Status WriteFileAtomic(const std::string& path, const std::string& content) {
  Result<AtomicFile> f = AtomicFile::Create(path);
  if (!f) return Error(f.error());
  if (Status s = f->Write(content); !s) return s;
  return f->Commit();
}

// One allocation of the file's size and read(2) straight into it: a stringstream
// grew its buffer by doubling and copied it out again, three times the memory
// traffic and page faults for a 20 MB posture set.
Result<std::string> ReadFile(const std::string& path) {
  const int fd = open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return Error(path + ": cannot open: " + std::strerror(errno));
  struct stat st {};
  std::string out;
  if (fstat(fd, &st) == 0 && S_ISREG(st.st_mode)) out.resize(st.st_size);
  size_t got = 0;
  char chunk[65536];
  for (;;) {
    // Into the string while it has room, then by chunks: a pipe, or a file that grew.
    const bool room = got < out.size();
    const ssize_t n = room ? read(fd, out.data() + got, out.size() - got)
                           : read(fd, chunk, sizeof chunk);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) {
      const std::string why = std::strerror(errno);
      close(fd);
      return Error(path + ": read failed: " + why);
    }
    if (n == 0) break;
    if (!room) out.append(chunk, static_cast<size_t>(n));
    got += static_cast<size_t>(n);
  }
  out.resize(got);  // a file that shrank
  close(fd);
  return out;
}

std::string UnusedPath(const std::string& stem, const std::string& ext) {
  std::string p = stem + ext;
  for (int n = 1; std::filesystem::exists(p); ++n)
    p = stem + "." + std::to_string(n) + ext;
  return p;
}

}  // namespace tensorcal::formats
