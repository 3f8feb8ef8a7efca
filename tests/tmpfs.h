// A real, small tmpfs mounted by a test (it needs CAP_SYS_ADMIN: the test skips
// when the mount is refused), filled to the last byte and freed again, to see
// what a full disk does to the daemon.
#pragma once

#include <sys/mount.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <string>

namespace tensorcal::testing {

class Tmpfs {
 public:
  // Mounts a tmpfs of `size` ("3m") on `dir` (created); see ok() and error().
  Tmpfs(const std::filesystem::path& dir, const std::string& size) : dir_(dir) {
    std::filesystem::create_directories(dir_);
    ok_ = mount("tmpfs", dir_.c_str(), "tmpfs", 0, ("size=" + size).c_str()) == 0;
    if (!ok_) error_ = std::strerror(errno);
  }
  Tmpfs(const Tmpfs&) = delete;
  Tmpfs& operator=(const Tmpfs&) = delete;
  ~Tmpfs() {
    if (ok_) umount2(dir_.c_str(), MNT_DETACH);
  }
  bool ok() const { return ok_; }
  const std::string& error() const { return error_; }
  // Writes a filler file until the disk refuses (ENOSPC); its size in bytes.
  size_t Fill() {
    std::ofstream f(filler(), std::ios::binary | std::ios::app);
    const std::string chunk(4096, 'x');
    size_t n = 0;
    while (f.write(chunk.data(), chunk.size()) && f.flush()) n += chunk.size();
    return n;
  }
  // Removes the filler: the space comes back.
  void Free() { std::filesystem::remove(filler()); }

 private:
  std::filesystem::path filler() const { return dir_ / "filler"; }
  std::filesystem::path dir_;
  bool ok_ = false;
  std::string error_;
};

}  // namespace tensorcal::testing
