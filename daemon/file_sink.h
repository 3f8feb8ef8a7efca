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
#include "daemon/sink_table.h"
#include "formats/key_table.h"

namespace tensorcal::daemon {

struct FileSinkOptions {
  std::string path;        // [stream] file: the file, appended to ("" : none)
  double rotate_mb = 256;  // [stream] file_rotate_mb: renamed beyond this (MB, 1e6 bytes)
  bool IsValid(std::string* error) const;
};
// Its keys, prefix + "file" and prefix + "file_rotate_mb".
std::vector<formats::Key<FileSinkOptions>> FileSinkKeys(const std::string& prefix);
// Its row of the output table (daemon/sink_table.h): "file", in [stream].
SinkRow FileSinkRow();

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
