// FileSink: the stream's TENSOR lines appended to a file for the survey log
// ([stream] file), renamed to FILE.<UTC> once it passes rotate_mb.
//
// It writes on the processing thread through stdio's buffer, as the daemon
// always has; a write or open error makes it "failing: <why>" in STATUS (logged
// at most once a minute, with a count), the lines are counted as dropped, and it
// is "ok" again as soon as a write goes through.
#pragma once

#include <cstdio>
#include <mutex>
#include <string>
#include <vector>

#include "daemon/error_throttle.h"
#include "daemon/sink.h"

namespace tensorcal::daemon {

struct FileSinkOptions {
  std::string path;        // the file; appended to
  double rotate_mb = 256;  // renamed beyond this size (MB, 1e6 bytes)
  bool IsValid(std::string* error) const;
};

class FileSink final : public Sink {
 public:
  explicit FileSink(FileSinkOptions o);
  ~FileSink() override;
  std::string_view name() const override { return "file"; }
  void Publish(std::span<const Line> lines) override;
  SinkHealth Health() const override;
  // The files rotated so far (the newest last), for tests and the log.
  const std::vector<std::string>& rotated() const { return rotated_; }

 private:
  void Open();
  void Fail(const std::string& why);
  void MaybeRotate();
  FileSinkOptions o_;
  std::FILE* f_ = nullptr;
  std::vector<std::string> rotated_;
  ErrorThrottle throttle_;
  mutable std::mutex mu_;  // guards health_ (Health() runs on the stream thread)
  SinkHealth health_;
};

}  // namespace tensorcal::daemon
