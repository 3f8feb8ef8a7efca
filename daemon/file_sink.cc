// FileSink: TENSOR lines to a rotated file.
#include "daemon/file_sink.h"

#include <spdlog/spdlog.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <limits>

#include "formats/atomic_file.h"
#include "formats/calibration_json.h"

namespace tensorcal::daemon {

std::vector<formats::Key<FileSinkOptions>> FileSinkKeys(const std::string& prefix) {
  const FileSinkOptions d;
  return {
      formats::Text<FileSinkOptions>(
          prefix + "file", [](auto& o) -> auto& { return o.path; }, d.path, {},
          "a file sink of the same lines"),
      formats::Number<FileSinkOptions>(
          prefix + "file_rotate_mb", [](auto& o) -> auto& { return o.rotate_mb; },
          d.rotate_mb, {0, std::numeric_limits<double>::infinity(), true},
          "renamed to FILE.<UTC> beyond this"),
  };
}

SinkRow FileSinkRow() {
  return SinkRowOf<FileSinkOptions>({
      .name = "file",
      .section = "stream",
      .keys = FileSinkKeys,
      .enabled = [](const FileSinkOptions& o) { return !o.path.empty(); },
      .open = [](const FileSinkOptions& o,
                 const SinkContext&) -> Result<std::unique_ptr<Sink>> {
        return std::unique_ptr<Sink>(std::make_unique<FileSink>(o));
      },
  });
}

bool FileSinkOptions::IsValid(std::string* error) const {
  if (path.empty() || !(rotate_mb > 0)) {
    *error = "[stream] file needs a path and file_rotate_mb > 0";
    return false;
  }
  return true;
}

FileSink::FileSink(FileSinkOptions o) : o_(std::move(o)) { Open(); }

FileSink::~FileSink() {
  if (f_) std::fclose(f_);
}

void FileSink::Open() {
  f_ = std::fopen(o_.path.c_str(), "a");
  if (!f_)
    return Fail("cannot open the stream file: " + std::string(std::strerror(errno)));
  std::lock_guard<std::mutex> l(mu_);
  health_.ok = true;
  health_.why.clear();
}

void FileSink::Fail(const std::string& why) {
  if (auto line = throttle_.Note(why)) spdlog::error("{}: {}", o_.path, *line);
  std::lock_guard<std::mutex> l(mu_);
  health_.ok = false;
  health_.why = why;
}

void FileSink::Publish(std::span<const Line> lines) {
  if (!f_) Open();
  uint64_t lost = 0, tensors = 0;
  for (const Line& l : lines) {
    if (l.cls != LineClass::kTensor) continue;
    ++tensors;
    if (!f_ || std::fwrite(l.json.data(), 1, l.json.size(), f_) != l.json.size() ||
        std::fputc('\n', f_) == EOF)
      ++lost;
  }
  const bool flushed = f_ && std::fflush(f_) == 0;
  if (f_ && !flushed) {
    lost = tensors;  // stdio holds at most its buffer; these may not be on disk
    Fail(std::strerror(errno));
  }
  {
    std::lock_guard<std::mutex> l(mu_);
    health_.dropped += lost;
    if (flushed && tensors > lost) {  // written again: space came back
      health_.ok = true;
      health_.why.clear();
    }
  }
  if (f_) MaybeRotate();
}

void FileSink::MaybeRotate() {
  if (std::ftell(f_) <= o_.rotate_mb * 1e6) return;
  std::fclose(f_);
  f_ = nullptr;
  const std::string to = formats::UnusedPath(o_.path + "." + formats::NowIso8601(), "");
  std::error_code ec;
  std::filesystem::rename(o_.path, to, ec);
  if (ec)
    Fail("cannot rotate to " + to + ": " + ec.message());
  else
    rotated_.push_back(to);
  Open();
}

SinkHealth FileSink::Health() const {
  std::lock_guard<std::mutex> l(mu_);
  return health_;
}

}  // namespace tensorcal::daemon
