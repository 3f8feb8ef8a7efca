// RotatingCapture: the capture, rotated by size and age, and kept bounded and
// retried when the disk fails it.
#include "daemon/rotating_capture.h"

#include <spdlog/spdlog.h>

#include <filesystem>

#include "formats/atomic_file.h"
#include "formats/calibration_json.h"

namespace tensorcal::daemon {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

bool RotatingCaptureOptions::IsValid(std::string* error) const {
  if (folder.empty() || !(rotate_mb > 0) || !(rotate_h > 0) || !(retry_s > 0) ||
      !(log_every_s >= 0) || !(flush_s > 0)) {
    *error =
        "[capture] needs a folder, rotate_mb > 0, rotate_h > 0, retry_s > 0, "
        "log_every_s >= 0 and flush_s > 0";
    return false;
  }
  return true;
}

RotatingCapture::RotatingCapture(RotatingCaptureOptions o, std::string header_json)
    : o_(std::move(o)), header_(std::move(header_json)), throttle_(o_.log_every_s) {}

RotatingCapture::~RotatingCapture() {
  if (w_) {
    if (Status s = w_->Flush(); !s) spdlog::error("capture: {}", s.error());
    w_->Discard();  // said once; the writer's own close must not say it again
  }
}

Status RotatingCapture::Open() { return OpenNext() ? Status::Ok() : Status(Error(why_)); }

bool RotatingCapture::OpenNext() {
  tried_ = Clock::now();
  if (w_) {
    if (Status s = w_->Flush(); !s) {
      Fail(s.error());
      return false;
    }
  }
  w_.reset();
  const fs::path p = formats::UnusedPath(
      (fs::path(o_.folder) / ("capture-" + formats::NowIso8601())).string(), ".tcap");
  auto w = capture::CaptureWriter::Create(p.string(), header_, o_.flush_s);
  if (!w) {
    std::error_code ec;  // no empty file per retry on a full disk
    if (fs::exists(p, ec) && fs::file_size(p, ec) <= header_.size() + 14)
      fs::remove(p, ec);
    Fail(w.error());
    return false;
  }
  w_ = std::move(*w);
  opened_ = Clock::now();
  files_.push_back(w_->path());
  if (!why_.empty()) {
    spdlog::info("capture: resumed in {} ({} records lost while failing)", w_->path(),
                 lost_now_);
    why_.clear();
  }
  return true;
}

void RotatingCapture::Fail(const std::string& why) {
  if (w_) {
    w_->Discard();  // what it held is lost: counted, not kept growing
    w_.reset();
  }
  dropped_ += pending_;
  lost_now_ += pending_;
  pending_ = 0;
  why_ = lost_why_ = why;
  if (auto line = throttle_.Note(why)) spdlog::error("capture: {}", *line);
}

void RotatingCapture::Add(const capture::Record& r) {
  if (!w_) {
    ++dropped_;
    ++lost_now_;
    return;
  }
  w_->Add(r);
  ++pending_;
}

void RotatingCapture::AddAdc(const drivers::adc::AdcBlock& b) {
  capture::Record r = capture::AdcRecord(b);
  if (w_ && lost_now_ > 0) {  // the hole the failure left, for replay to report
    const std::string lost =
        "capture lost " + std::to_string(lost_now_) + " records (" + lost_why_ + ")";
    r.adc.gap_reason = b.gap_before ? b.gap_reason + "; " + lost : lost;
    r.adc.gap_before = true;
    lost_now_ = 0;
  }
  Add(r);
}

void RotatingCapture::Tick() {
  const auto now = Clock::now();
  if (!w_) {
    if (!why_.empty() && now - tried_ >= std::chrono::duration<double>(o_.retry_s))
      OpenNext();
    return;
  }
  if (Status s = w_->MaybeFlush(); !s) return Fail(s.error());
  if (w_->buffered_bytes() == 0) pending_ = 0;
  const bool big = w_->bytes_written() > o_.rotate_mb * 1e6;
  const bool old = now - opened_ > std::chrono::duration<double>(o_.rotate_h * 3600);
  if (big || old) OpenNext();
}

SinkHealth RotatingCapture::Health() const {
  return {.ok = why_.empty(), .why = why_, .dropped = dropped_};
}

}  // namespace tensorcal::daemon
