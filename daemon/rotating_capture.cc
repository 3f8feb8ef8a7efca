// RotatingCapture: the capture, rotated by size and age.
#include "daemon/rotating_capture.h"

#include <spdlog/spdlog.h>

#include <filesystem>

#include "formats/calibration_json.h"

namespace tensorcal::daemon {

namespace fs = std::filesystem;

bool RotatingCaptureOptions::IsValid(std::string* error) const {
  if (folder.empty() || !(rotate_mb > 0) || !(rotate_h > 0)) {
    *error = "[capture] needs a folder, rotate_mb > 0 and rotate_h > 0";
    return false;
  }
  return true;
}

RotatingCapture::RotatingCapture(RotatingCaptureOptions o, std::string header_json)
    : o_(std::move(o)), header_(std::move(header_json)) {}

RotatingCapture::~RotatingCapture() {
  if (w_) {
    if (Status s = w_->Flush(); !s) spdlog::error("{}", s.error());
  }
}

Status RotatingCapture::Open() {
  if (w_) {
    if (Status s = w_->Flush(); !s) return s;
  }
  w_.reset();
  const std::string stem = "capture-" + formats::NowIso8601();
  fs::path p = fs::path(o_.folder) / (stem + ".tcap");
  for (int n = 1; fs::exists(p); ++n)  // two files within one second
    p = fs::path(o_.folder) / (stem + "." + std::to_string(n) + ".tcap");
  auto w = capture::CaptureWriter::Create(p.string(), header_);
  if (!w) return Error(w.error());
  w_ = std::move(*w);
  opened_ = std::chrono::steady_clock::now();
  files_.push_back(w_->path());
  return Status::Ok();
}

Status RotatingCapture::Tick() {
  if (!w_) return Status::Ok();
  if (Status s = w_->MaybeFlush(); !s) return s;
  const bool big = w_->bytes_written() > o_.rotate_mb * 1e6;
  const bool old = std::chrono::steady_clock::now() - opened_ >
                   std::chrono::duration<double>(o_.rotate_h * 3600);
  return big || old ? Open() : Status::Ok();
}

}  // namespace tensorcal::daemon
